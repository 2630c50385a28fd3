//! The glTF metallic-roughness BRDF against the specification, not against
//! our own BSDF: a floor of three materials (a rough metal, a dielectric
//! with `KHR_materials_specular` and `KHR_materials_ior`, a half-metal)
//! under one directional light, with nothing else in the scene. Each
//! pixel's radiance is then f(v, l) E (n . l) exactly (no indirect light:
//! what the floor reflects leaves the scene), with f written out below
//! from Appendix B of the glTF 2.0 specification and the two extensions'
//! texts, in f64, and averaged over the pixel's footprint.

use serde_json::{Value, json};
use sppm_tests::gltf::{Mesh, add_punctual_light, document, quad, write};
use sppm_tests::image::Rgb;
use sppm_tests::procs;

/// A material of the floor: base colour, metallic, roughness, and for a
/// dielectric the specular factor, specular colour and IOR.
#[derive(Clone, Copy)]
struct Material {
    base: [f64; 3],
    metallic: f64,
    roughness: f64,
    specular: f64,
    specular_color: [f64; 3],
    ior: f64,
}

/// x < -1, -1 <= x < 1, x >= 1.
const MATERIALS: [Material; 3] = [
    Material {
        base: [0.95, 0.64, 0.54],
        metallic: 1.0,
        roughness: 0.35,
        specular: 1.0,
        specular_color: [1.0; 3],
        ior: 1.5,
    },
    Material {
        base: [0.2, 0.4, 0.7],
        metallic: 0.0,
        roughness: 0.5,
        specular: 0.8,
        specular_color: [1.0, 0.8, 0.6],
        ior: 1.7,
    },
    Material {
        base: [0.8, 0.8, 0.3],
        metallic: 0.5,
        roughness: 0.3,
        specular: 1.0,
        specular_color: [1.0; 3],
        ior: 1.5,
    },
];

/// Which of `MATERIALS` the floor has at x.
fn material_index(x: f64) -> usize {
    if x < -1.0 {
        0
    } else if x < 1.0 {
        1
    } else {
        2
    }
}

/// The floor's x where pixel (px, py)'s centre ray meets it (rows below
/// the horizon).
fn centre_floor_x(px: usize, py: usize) -> f64 {
    let t = (YFOV / 2.0).tan();
    let aspect = IMAGE[0] as f64 / IMAGE[1] as f64;
    let sy = (1.0 - 2.0 * (py as f64 + 0.5) / IMAGE[1] as f64) * t;
    let sx = (2.0 * (px as f64 + 0.5) / IMAGE[0] as f64 - 1.0) * t * aspect;
    -sx / sy.min(-1e-9)
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn unit(a: [f64; 3]) -> [f64; 3] {
    let n = dot(a, a).sqrt();
    a.map(|c| c / n)
}

/// glTF 2.0, Appendix B (B.3.1-B.3.5), with KHR_materials_specular and
/// KHR_materials_ior: for view v and light l about normal n = +y,
///
/// ```text
/// D = a^2 / (pi ((n.h)^2 (a^2 - 1) + 1)^2),  a = roughness^2
/// V = 1 / (2 (n.l sqrt((n.v)^2 (1 - a^2) + a^2) + n.v sqrt((n.l)^2 (1 - a^2) + a^2)))
/// metal      = F(c, 1) D V
/// dielectric = (1 - F(f0, f90)) c / pi + F(f0, f90) D V
/// f0 = min(((ior - 1) / (ior + 1))^2 specular_color, 1) specular, f90 = specular
/// F(f0, f90) = f0 + (f90 - f0) (1 - |v.h|)^5
/// f = mix(dielectric, metal, metallic)
/// ```
fn brdf(m: &Material, v: [f64; 3], l: [f64; 3]) -> [f64; 3] {
    let (nv, nl) = (v[1], l[1]);
    if nv <= 0.0 || nl <= 0.0 {
        return [0.0; 3];
    }
    let h = unit([v[0] + l[0], v[1] + l[1], v[2] + l[2]]);
    let (nh, vh) = (h[1], dot(v, h).abs());
    let a2 = m.roughness.powi(4);
    let d = a2 / (std::f64::consts::PI * (nh * nh * (a2 - 1.0) + 1.0).powi(2));
    let vis =
        0.5 / (nl * (nv * nv * (1.0 - a2) + a2).sqrt() + nv * (nl * nl * (1.0 - a2) + a2).sqrt());
    let w = (1.0 - vh).powi(5);
    let f0_ior = ((m.ior - 1.0) / (m.ior + 1.0)).powi(2);
    [0, 1, 2].map(|c| {
        let metal = (m.base[c] + (1.0 - m.base[c]) * w) * d * vis;
        let f0 = (f0_ior * m.specular_color[c]).min(1.0) * m.specular;
        let f = f0 + (m.specular - f0) * w;
        let dielectric = (1.0 - f) * m.base[c] / std::f64::consts::PI + f * d * vis;
        dielectric * (1.0 - m.metallic) + metal * m.metallic
    })
}

/// The light comes from far away, low over the floor's far end, so that
/// the highlights lie in the view: l = unit(0, 1, -3), irradiance E on a
/// surface facing it.
const TO_LIGHT: [f64; 3] = [0.0, 0.316_227_766_016_837_94, -0.948_683_298_050_513_8];
const E: f64 = 2.0;
const IMAGE: [usize; 2] = [48, 32];
const YFOV: f64 = 0.8;

fn scene() -> Value {
    let meshes: Vec<Mesh> = [(-20.0, -1.0), (-1.0, 1.0), (1.0, 20.0)]
        .iter()
        .zip(MATERIALS)
        .map(|(&(x0, x1), m)| Mesh {
            // The floor y = -1 (facing up), from z = 0 to z = -60.
            triangles: quad(
                [x0, -1.0, 0.0],
                [x1, -1.0, 0.0],
                [x1, -1.0, -60.0],
                [x0, -1.0, -60.0],
            )
            .to_vec(),
            material: json!({
                "pbrMetallicRoughness": {
                    "baseColorFactor": [m.base[0], m.base[1], m.base[2], 1.0],
                    "metallicFactor": m.metallic,
                    "roughnessFactor": m.roughness
                },
                "extensions": {
                    "KHR_materials_specular": {
                        "specularFactor": m.specular,
                        "specularColorFactor": m.specular_color
                    },
                    "KHR_materials_ior": {"ior": m.ior}
                }
            }),
        })
        .collect();
    let mut doc = document(&meshes, Some(([0.0; 3], YFOV as f32)));
    doc["extensionsUsed"]
        .as_array_mut()
        .unwrap()
        .push("KHR_materials_ior".into());
    // The light shines along its node's -z: turned from (0, 0, -1) to
    // -TO_LIGHT, about x.
    let travel = TO_LIGHT.map(|c| -c);
    let (a, b) = ([0.0, 0.0, -1.0], travel);
    let axis = [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ];
    let w = 1.0 + dot(a, b);
    let n = (dot(axis, axis) + w * w).sqrt();
    let q = [axis[0] / n, axis[1] / n, axis[2] / n, w / n].map(|c| c as f32);
    add_punctual_light(
        &mut doc,
        json!({"type": "directional", "color": [1.0, 1.0, 1.0], "intensity": E}),
        [0.0, 5.0, 0.0],
        q,
    );
    doc
}

/// Each pixel's expected radiance: f E (n . l) averaged over 24 x 24 points
/// of the pixel (the box filter); None where a point misses the floor.
fn expected() -> Vec<Option<[f64; 3]>> {
    let t = (YFOV / 2.0).tan();
    let aspect = IMAGE[0] as f64 / IMAGE[1] as f64;
    let k = 24;
    let mut out = Vec::new();
    for py in 0..IMAGE[1] {
        for px in 0..IMAGE[0] {
            let mut sum = Some([0.0; 3]);
            for j in 0..k {
                for i in 0..k {
                    let u = (px as f64 + (i as f64 + 0.5) / k as f64) / IMAGE[0] as f64;
                    let v = (py as f64 + (j as f64 + 0.5) / k as f64) / IMAGE[1] as f64;
                    let d = unit([(2.0 * u - 1.0) * t * aspect, (1.0 - 2.0 * v) * t, -1.0]);
                    let s = -1.0 / d[1];
                    let p = [s * d[0], -1.0, s * d[2]];
                    if d[1] >= 0.0 || p[2] < -60.0 || p[0].abs() > 20.0 {
                        sum = None;
                        continue;
                    }
                    // A pixel across a seam of two materials is left out:
                    // its average depends on where its few samples fall.
                    let m = material_index(p[0]);
                    if m != material_index(centre_floor_x(px, py)) {
                        sum = None;
                        continue;
                    }
                    let f = brdf(&MATERIALS[m], d.map(|c| -c), TO_LIGHT);
                    if let Some(sum) = sum.as_mut() {
                        for c in 0..3 {
                            sum[c] += f[c] * E * TO_LIGHT[1];
                        }
                    }
                }
            }
            out.push(sum.map(|s| s.map(|s| s / (k * k) as f64)));
        }
    }
    out
}

/// Which of the 9 groups (material x band of 4 rows, rows 20-31) pixel
/// (x, y) falls in, if any. Near the horizon (rows 16-19, the floor beyond
/// 8 m) a pixel spans metres of floor, and its few samples tell little of
/// its average; above it is the sky.
fn group(x: usize, y: usize) -> Option<usize> {
    if y < 20 {
        return None;
    }
    let m = material_index(centre_floor_x(x, y));
    Some(m * 3 + (y - 20) / 4)
}

/// The relative error of each group's summed radiance (per channel) in
/// the render of `flags` with `seed`, against the specification's.
fn group_errors(dir: &std::path::Path, flags: &[&str], seed: &str) -> Vec<f64> {
    let path = write(dir, "floor.gltf", &scene());
    let out = dir.join(format!("{}-{seed}.exr", flags[1]));
    let size = [
        "--width",
        "48",
        "--height",
        "32",
        "--workers",
        "1",
        "--seed",
        seed,
    ];
    procs::render(&path, &out, &[&size[..], flags].concat());
    let img = Rgb::read(&out);
    let want = expected();
    let (mut got_sum, mut want_sum) = ([[0.0f64; 3]; 9], [[0.0f64; 3]; 9]);
    for (k, w) in want.iter().enumerate() {
        let (x, y) = (k % IMAGE[0], k / IMAGE[0]);
        let got = img.at(x, y);
        if y < IMAGE[1] / 2 {
            assert!(
                got == [0.0; 3],
                "{}: pixel ({x}, {y}) sees the sky, but {got:?}",
                flags[1]
            );
            continue;
        }
        // A pixel across a seam of two materials is left out (None).
        if let (Some(g), Some(w)) = (group(x, y), w) {
            for c in 0..3 {
                got_sum[g][c] += got[c] as f64;
                want_sum[g][c] += w[c];
            }
        }
    }
    (0..9)
        .flat_map(|g| (0..3).map(move |c| (g, c)))
        .map(|(g, c)| got_sum[g][c] / want_sum[g][c] - 1.0)
        .collect()
}

/// The renders, and the most a group's relative error may be: 8 sd of a
/// group's error over seeds 1-8 (`measure_glossy_noise`, 2026-12-22: pt
/// 0.00136, SPPM 0.00001, pm 0.00120; the largest mean error of a group
/// over those seeds was 0.0009, 0.00002 and 0.0010: no bias beside the
/// noise), and for SPPM, whose 64 stratified iterations leave almost no
/// noise, the 24 x 24 quadrature's own error beside it (the means moved
/// by 0.0001 from 8 x 8 points to 24 x 24). The mistakes it guards
/// against are larger: broken on purpose, f90 = 1 for the dielectric
/// instead of the specular factor moved pt's worst group by 0.20, and a
/// visibility term 5% too large by 0.05.
const RENDERS: [(&[&str], f64); 3] = [
    (&["--integrator", "pt", "--spp", "64"], 0.011),
    (
        &[
            "--integrator",
            "sppm",
            "--iterations",
            "64",
            "--photons-per-iteration",
            "2000",
        ],
        0.0002,
    ),
    (
        &[
            "--integrator",
            "pm",
            "--spp",
            "64",
            "--global-photons",
            "2000",
            "--caustic-photons",
            "2000",
        ],
        0.0096,
    ),
];

/// pt, SPPM and pm against the specification's radiance, group by group.
#[test]
fn the_metallic_roughness_brdf_matches_the_specification() {
    let dir = procs::scratch("glossy");
    for (flags, tol) in RENDERS {
        let e = group_errors(&dir, flags, "1");
        let worst = e.iter().fold(0f64, |m, x| m.max(x.abs()));
        assert!(
            worst <= tol,
            "{}: a group is {worst:.4} off the specification (at most {tol})",
            flags[1]
        );
    }
}

/// `GLOSSY_SEEDS=1,...,8 cargo test --release -p sppm-tests --test glossy
/// -- --ignored --nocapture`: each render's sd of a group's error.
#[test]
#[ignore]
fn measure_glossy_noise() {
    let dir = procs::scratch("glossy-noise");
    let var = std::env::var("GLOSSY_SEEDS").unwrap_or_else(|_| "1,2,3,4".into());
    for (flags, _) in RENDERS {
        let all: Vec<Vec<f64>> = var
            .split(',')
            .map(|s| group_errors(&dir, flags, s))
            .collect();
        let n = all.len() as f64;
        let k = all[0].len();
        let means: Vec<f64> = (0..k)
            .map(|j| all.iter().map(|v| v[j]).sum::<f64>() / n)
            .collect();
        let sd = ((0..k)
            .map(|j| all.iter().map(|v| (v[j] - means[j]).powi(2)).sum::<f64>())
            .sum::<f64>()
            / (k as f64 * (n - 1.0)))
            .sqrt();
        let worst_mean = means.iter().fold(0f64, |m, x| m.max(x.abs()));
        let worst = all.iter().flatten().fold(0f64, |m, x| m.max(x.abs()));
        eprintln!(
            "{}: sd of a group {sd:.5}, largest mean over seeds {worst_mean:.5}, worst {worst:.5}",
            flags[1]
        );
    }
}

/// Rough metal spheres (roughness 0.2, 0.4, 0.6) on a grey floor under a
/// square light, against Mitsuba 3's `principled` BSDF (metallic 1:
/// Schlick Fresnel from the base colour, GGX with alpha = roughness^2;
/// `scenes/glossy-spheres/README.md` has the mapping and the known
/// differences). Compared over four regions, the floor and each sphere
/// where it faces the camera (n . v >= 0.5: Mitsuba's Smith masking is the
/// separable form, glTF's the height-correlated one, which differ most at
/// grazing angles), from the 8 x 8-pixel blocks the mask gives wholly to
/// one region: each region's summed radiance per channel, ours and the
/// reference's.
fn sphere_regions(flags: &[&str], seed: &str) -> Vec<(f64, f64)> {
    let scene_dir = procs::repo().join("scenes/glossy-spheres");
    let dir = procs::scratch(&format!("glossy-spheres-{}-{seed}", flags[1]));
    let out = dir.join("out.exr");
    let size = [
        "--width",
        "128",
        "--height",
        "96",
        "--workers",
        "1",
        "--seed",
        seed,
    ];
    procs::render(
        &scene_dir.join("scene.gltf"),
        &out,
        &[&size[..], flags].concat(),
    );
    let ours = Rgb::read(&out).block_average(8);
    let reference = Rgb::read(&scene_dir.join("reference.exr")).block_average(8);
    let mask = Rgb::read(&scene_dir.join("reference.mask.exr")).block_average(8);
    let mut sums = vec![(0.0, 0.0); 12];
    for k in 0..ours.data.len() {
        let m = mask.data[k][0];
        // A block wholly in region 1 (the floor) to 4 (sphere 2).
        if m < 1.0 || m.fract() != 0.0 {
            continue;
        }
        for c in 0..3 {
            let s = &mut sums[(m as usize - 1) * 3 + c];
            s.0 += ours.data[k][c] as f64;
            s.1 += reference.data[k][c] as f64;
        }
    }
    sums
}

/// Our renders of the spheres, and each region's sd of its relative error
/// (the largest of its channels; floor, spheres 0, 1, 2) over seeds 1-8
/// (`measure_glossy_spheres_noise`, 2026-12-22; the regions' mean errors
/// over those seeds were all within 0.002 for pt and 0.0072 for SPPM, with
/// no sign beyond the noise). A region may be off by 5 of its sd, plus the
/// reference's own noise (16 x 1,024 samples a pixel: a quarter of pt's sd
/// or less, 0.001 on the floor) and, on a sphere, 1% for the masking's
/// known difference (README).
const SPHERE_RENDERS: [(&[&str], [f64; 4]); 2] = [
    (
        &["--integrator", "pt", "--spp", "1024"],
        [0.00042, 0.00944, 0.00408, 0.00138],
    ),
    (
        &["--integrator", "sppm", "--iterations", "256"],
        [0.00062, 0.01275, 0.02829, 0.01083],
    ),
];

#[test]
fn rough_metal_spheres_match_mitsuba() {
    for (flags, sd) in SPHERE_RENDERS {
        let regions = sphere_regions(flags, "1");
        for (j, &(ours, reference)) in regions.iter().enumerate() {
            let region = j / 3;
            let tol = 5.0 * sd[region] + if region == 0 { 0.001 } else { 0.01 };
            let e = ours / reference - 1.0;
            assert!(
                reference > 0.0 && e.abs() <= tol,
                "{}: region {region} (0 the floor, then the spheres) channel {} is {e:+.4} off Mitsuba's (at most {tol:.4})",
                flags[1],
                j % 3
            );
        }
    }
}

/// `GLOSSY_SEEDS=1,...,8 cargo test --release -p sppm-tests --test glossy
/// -- --ignored --nocapture`: per render, the sd of a region's relative
/// error over seeds, and its mean.
#[test]
#[ignore]
fn measure_glossy_spheres_noise() {
    let var = std::env::var("GLOSSY_SEEDS").unwrap_or_else(|_| "1,2,3,4".into());
    for (flags, _) in SPHERE_RENDERS {
        let all: Vec<Vec<f64>> = var
            .split(',')
            .map(|s| {
                sphere_regions(flags, s)
                    .iter()
                    .map(|r| r.0 / r.1 - 1.0)
                    .collect()
            })
            .collect();
        let n = all.len() as f64;
        for j in 0..all[0].len() {
            let mean = all.iter().map(|v| v[j]).sum::<f64>() / n;
            let sd = (all.iter().map(|v| (v[j] - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            eprintln!(
                "{} region {} channel {}: mean {mean:+.5}, sd {sd:.5}",
                flags[1],
                j / 3 + 1,
                j % 3
            );
        }
    }
}
