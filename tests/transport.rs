//! Light transport checked against answers that do not come from our own
//! renders: exact zeros where no light can arrive, and closed forms.

use serde_json::Value;
use sppm_tests::gltf::{Mesh, document, facing_quad, lambert, write};
use sppm_tests::image::Rgb;
use sppm_tests::procs;

/// A double-sided grey panel (z = -3, 20 m wide) filling the view of a
/// camera at the origin, a grey wall behind it (z = -5), and an emitting
/// quad 1 m wide at `light_z`. Behind the panel (z < -3) it faces the
/// back wall, so the panel's far side gets the light bounced off that
/// wall: photons after a bounce, which are the ones SPPM deposits (the
/// first hit is direct light, from next-event estimation). In front of
/// the panel (z > -3) it faces the side the camera sees.
fn thin_wall(light_z: f32) -> Value {
    let mut panel = lambert([0.8; 3], [0.0; 3]);
    panel["doubleSided"] = Value::Bool(true);
    // Facing away from the camera: towards the back wall, or the panel.
    let light = facing_quad(light_z, 0.5)
        .iter()
        .map(|&[a, b, c]| [a, c, b])
        .collect();
    let mut doc = document(
        &[
            Mesh {
                triangles: facing_quad(-3.0, 10.0),
                material: panel,
            },
            Mesh {
                triangles: facing_quad(-5.0, 10.0),
                material: lambert([0.8; 3], [0.0; 3]),
            },
            Mesh {
                triangles: light,
                material: emitter(20.0),
            },
        ],
        Some(([0.0, 0.0, 0.0], 0.6)),
    );
    uses_emissive_strength(&mut doc);
    doc
}

/// A black emitter of radiance `l` (KHR_materials_emissive_strength).
fn emitter(l: f64) -> Value {
    let mut m = lambert([0.0; 3], [1.0; 3]);
    m["extensions"]["KHR_materials_emissive_strength"] = serde_json::json!({"emissiveStrength": l});
    m
}

fn uses_emissive_strength(doc: &mut Value) {
    doc["extensionsUsed"]
        .as_array_mut()
        .unwrap()
        .push("KHR_materials_emissive_strength".into());
}

/// No light leaks through a wall of no thickness: the photons that land
/// on its far side are on the same plane as the visible points of the
/// near side, within their radius, and must be neither flux nor count
/// (the near side's exact answer is 0, whatever the noise). The same wall
/// lit from the camera's side is bright, so the test sees light where it
/// arrives: SPPM, PPM and pm.
#[test]
fn no_light_leaks_through_a_thin_wall() {
    let dir = procs::scratch("thin-wall");
    let behind = write(&dir, "behind.gltf", &thin_wall(-4.0));
    let in_front = write(&dir, "in-front.gltf", &thin_wall(-2.0));
    let size = ["--width", "24", "--height", "16", "--workers", "1"];
    let integrators: [(&str, &[&str]); 3] = [
        (
            "sppm",
            &["--iterations", "6", "--photons-per-iteration", "20000"],
        ),
        (
            "ppm",
            &["--iterations", "4", "--photons-per-iteration", "20000"],
        ),
        (
            "pm",
            &[
                "--spp",
                "2",
                "--global-photons",
                "20000",
                "--caustic-photons",
                "2000",
                "--final-gather",
                "4",
            ],
        ),
    ];
    for (integrator, flags) in integrators {
        let mean = |scene: &std::path::Path, name: &str| {
            let out = dir.join(format!("{integrator}-{name}.exr"));
            let args = [&["--integrator", integrator][..], &size, flags].concat();
            procs::render(scene, &out, &args);
            let img = Rgb::read(&out);
            let max = img.data.iter().flatten().fold(0f32, |m, &v| m.max(v));
            (img.channel_means()[0], max)
        };
        let (dark, brightest) = mean(&behind, "behind");
        assert_eq!(
            brightest, 0.0,
            "{integrator}: light leaked through the wall (mean {dark}, brightest pixel {brightest})"
        );
        let (lit, _) = mean(&in_front, "in-front");
        assert!(lit > 0.05, "{integrator}: the lit side is dark ({lit})");
    }
}

/// A light's outline: a fan of triangles around `centre` at height `z`,
/// radius `a`, cut at the (uneven) angles `degrees` (summing to 360), its
/// emitting side down (or up), with radiance `l`.
struct Fan {
    centre: [f64; 2],
    z: f64,
    a: f64,
    degrees: &'static [f64],
    l: f64,
    up: bool,
}

impl Fan {
    /// The outline's corners, counter-clockwise seen from above.
    fn corners(&self) -> Vec<[f64; 3]> {
        let mut phi = 0.0f64;
        let mut out = Vec::new();
        for d in self.degrees {
            out.push([
                self.centre[0] + self.a * phi.to_radians().cos(),
                self.centre[1] + self.a * phi.to_radians().sin(),
                self.z,
            ]);
            phi += d;
        }
        assert!(
            (phi - 360.0).abs() < 1e-9,
            "the slices sum to {phi} degrees"
        );
        out
    }

    fn mesh(&self) -> Mesh {
        let c = [self.centre[0] as f32, self.centre[1] as f32, self.z as f32];
        let v = self.corners();
        let f = |p: [f64; 3]| p.map(|x| x as f32);
        let triangles = (0..v.len())
            .map(|k| {
                let (a, b) = (f(v[k]), f(v[(k + 1) % v.len()]));
                // Counter-clockwise seen from the side that emits.
                if self.up { [c, a, b] } else { [c, b, a] }
            })
            .collect();
        Mesh {
            triangles,
            material: emitter(self.l),
        }
    }
}

/// Irradiance at `x` on a surface facing +z from a polygon of uniform
/// radiance `l` with corners `p` (in order): Lambert's formula, E = l/2
/// sum_i theta_i (Gamma_i . n), theta_i the angle the edge p_i p_(i+1)
/// subtends at x and Gamma_i the unit normal of the plane through x and
/// that edge (Arvo 1994, eq. 3). Written out here, not taken from the
/// renderer.
fn polygon_irradiance(x: [f64; 3], p: &[[f64; 3]], l: f64) -> f64 {
    let unit = |v: [f64; 3]| {
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        v.map(|c| c / n)
    };
    let sum: f64 = (0..p.len())
        .map(|i| {
            let a = unit([0, 1, 2].map(|k| p[i][k] - x[k]));
            let b = unit([0, 1, 2].map(|k| p[(i + 1) % p.len()][k] - x[k]));
            let cos = (a[0] * b[0] + a[1] * b[1] + a[2] * b[2]).clamp(-1.0, 1.0);
            let cross = [
                a[1] * b[2] - a[2] * b[1],
                a[2] * b[0] - a[0] * b[2],
                a[0] * b[1] - a[1] * b[0],
            ];
            cos.acos() * unit(cross)[2]
        })
        .sum();
    0.5 * l * sum.abs()
}

/// The formula checked against the disk's closed form, pi L sin^2 theta
/// on its axis, for a fine regular fan (whose area is the disk's to 1e-5).
#[test]
fn lamberts_polygon_formula_gives_the_disks_irradiance() {
    let degrees: Vec<f64> = vec![0.5; 720];
    let fan = Fan {
        centre: [0.0, 0.0],
        z: 2.0,
        a: 0.6,
        degrees: Box::leak(degrees.into_boxed_slice()),
        l: 3.0,
        up: false,
    };
    let e = polygon_irradiance([0.0, 0.0, 0.0], &fan.corners(), fan.l);
    let sin2 = 0.36 / (0.36 + 4.0);
    let disk = std::f64::consts::PI * 3.0 * sin2;
    assert!((e - disk).abs() < 1e-4 * disk, "{e} against {disk}");
}

/// The two lights of the emitter scenes: unequal triangles, unequal
/// radiance (6 and 1.5) and unequal size, so that a wrong choice of
/// emitter by power, or of a triangle by area, or a wrong area in a pdf
/// or a photon's flux, moves the image.
fn fans(z: f64, up: bool, a: [f64; 2], b: [f64; 2]) -> [Fan; 2] {
    [
        Fan {
            centre: a,
            z,
            a: 0.6,
            degrees: &[10.0, 50.0, 20.0, 80.0, 30.0, 60.0, 40.0, 70.0],
            l: 6.0,
            up,
        },
        Fan {
            centre: b,
            z,
            a: 0.3,
            degrees: &[100.0, 15.0, 45.0, 130.0, 70.0],
            l: 1.5,
            up,
        },
    ]
}

/// Albedo of the floor that the camera sees.
const FLOOR: f64 = 0.5;
/// The camera: height, yfov, image size (pixels), blocks of BLOCK pixels.
const HEIGHT: f64 = 1.5;
const YFOV: f64 = 1.0;
const IMAGE: [usize; 2] = [32, 16];
const BLOCK: usize = 4;

/// A camera at `HEIGHT` above (`x`, 0) looking straight down (-z), as in
/// `light_under_mirror`: up in the image is +y.
fn camera_at(doc: &mut Value, x: f64) {
    let nodes = doc["nodes"].as_array_mut().unwrap();
    let cam = nodes.last_mut().unwrap();
    cam["translation"] = serde_json::json!([x, 0.0, HEIGHT]);
    doc["cameras"][0]["perspective"]["yfov"] = serde_json::json!(YFOV);
    uses_emissive_strength(doc);
}

/// The floor point pixel position (u, v) in [0, 1]^2 looks at.
fn floor_point(camera_x: f64, u: f64, v: f64) -> [f64; 3] {
    let t = (YFOV / 2.0).tan();
    let aspect = IMAGE[0] as f64 / IMAGE[1] as f64;
    let (sx, sy) = ((2.0 * u - 1.0) * t * aspect, (1.0 - 2.0 * v) * t);
    [camera_x + HEIGHT * sx, HEIGHT * sy, 0.0]
}

/// Each block's expected radiance FLOOR / pi E, E averaged over the
/// block's footprint (16 x 16 points), with `e` the irradiance at a floor
/// point; None where `keep` refuses a corner of the block.
fn expected_blocks(
    camera_x: f64,
    e: impl Fn([f64; 3]) -> f64,
    keep: impl Fn([f64; 3]) -> bool,
) -> Vec<Option<f64>> {
    let (bw, bh) = (IMAGE[0] / BLOCK, IMAGE[1] / BLOCK);
    let mut out = Vec::new();
    for by in 0..bh {
        for bx in 0..bw {
            let at = |fx: f64, fy: f64| {
                let u = (bx as f64 + fx) * BLOCK as f64 / IMAGE[0] as f64;
                let v = (by as f64 + fy) * BLOCK as f64 / IMAGE[1] as f64;
                floor_point(camera_x, u, v)
            };
            let corners = [at(0.0, 0.0), at(1.0, 0.0), at(0.0, 1.0), at(1.0, 1.0)];
            if !corners.iter().all(|&p| keep(p)) {
                out.push(None);
                continue;
            }
            let n = 16;
            let mut sum = 0.0;
            for j in 0..n {
                for i in 0..n {
                    let p = at((i as f64 + 0.5) / n as f64, (j as f64 + 0.5) / n as f64);
                    sum += e(p);
                }
            }
            out.push(Some(FLOOR / std::f64::consts::PI * sum / (n * n) as f64));
        }
    }
    out
}

/// Lights facing down at height 2 over a grey floor: direct light only
/// (the lights reflect nothing, and nothing is above them), so the floor's
/// radiance is FLOOR / pi times the two polygons' irradiance.
fn direct_scene() -> (Value, [Fan; 2]) {
    let lights = fans(2.0, false, [0.0, 0.0], [1.8, 0.4]);
    let mut meshes = vec![Mesh {
        triangles: facing_quad(0.0, 4.0),
        material: lambert([FLOOR as f32; 3], [0.0; 3]),
    }];
    meshes.extend(lights.iter().map(Fan::mesh));
    let mut doc = document(&meshes, Some(([0.0; 3], 1.0)));
    camera_at(&mut doc, DIRECT_CAMERA);
    (doc, lights)
}
const DIRECT_CAMERA: f64 = 0.6;

/// Lights facing up at height 1 under an ideal mirror (F = 1) at height 2
/// over x < 0.2; the camera sees a grey floor for x >= 0.3 (black beyond),
/// lit only along light -> mirror -> floor: photons and caustic paths
/// alone. Its irradiance is that of the lights' images at height 3, all
/// of whose light reaches the floor through the mirror for x < 3.4 (and
/// no floor light comes back to the grey floor through the mirror).
/// The mirror scene, the outlines of the lights' two images and their radiance.
type MirrorScene = (Value, Vec<[f64; 3]>, Vec<[f64; 3]>, [f64; 2]);

fn mirror_scene() -> MirrorScene {
    let lights = fans(1.0, true, [-2.0, 0.0], [-3.3, 0.5]);
    let image = |f: &Fan| {
        f.corners()
            .into_iter()
            .map(|p| [p[0], p[1], 4.0 - p[2]])
            .collect::<Vec<_>>()
    };
    let mirror = serde_json::json!({
        "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 1.0, "roughnessFactor": 0.0}
    });
    let q = sppm_tests::gltf::quad;
    let mut meshes = vec![
        Mesh {
            triangles: q(
                [0.3, -4.0, 0.0],
                [4.0, -4.0, 0.0],
                [4.0, 4.0, 0.0],
                [0.3, 4.0, 0.0],
            )
            .to_vec(),
            material: lambert([FLOOR as f32; 3], [0.0; 3]),
        },
        Mesh {
            triangles: q(
                [-4.0, -4.0, 0.0],
                [0.3, -4.0, 0.0],
                [0.3, 4.0, 0.0],
                [-4.0, 4.0, 0.0],
            )
            .to_vec(),
            material: lambert([0.0; 3], [0.0; 3]),
        },
        Mesh {
            // Facing down.
            triangles: q(
                [-4.0, -4.0, 2.0],
                [-4.0, 4.0, 2.0],
                [0.2, 4.0, 2.0],
                [0.2, -4.0, 2.0],
            )
            .to_vec(),
            material: mirror,
        },
    ];
    meshes.extend(lights.iter().map(Fan::mesh));
    let mut doc = document(&meshes, Some(([0.0; 3], 1.0)));
    camera_at(&mut doc, MIRROR_CAMERA);
    let (a, b) = (image(&lights[0]), image(&lights[1]));
    (doc, a, b, [lights[0].l, lights[1].l])
}
const MIRROR_CAMERA: f64 = 1.7;

/// The emitter renders, each with (mean, block) tolerances: the mean over
/// the blocks of the signed relative error within 5 sd of a seed's mean,
/// and every block within 8 sd of a block, both sd measured over 16 seeds
/// (`measure_emitter_noise`; 2026-12-22, this machine):
///
/// | render | sd of a seed's mean | sd of a block | worst / sd seen |
/// |---|---|---|---|
/// | direct, pt | 0.00049 | 0.0047 | 5.5 |
/// | direct, sppm | 0.00032 | 0.0023 | 5.7 |
/// | direct, pm | 0.00127 | 0.0091 | 6.5 |
/// | mirror, sppm | 0.0042 | 0.0178 | 3.4 |
/// | mirror, pm | 0.0079 | 0.0388 | 4.2 |
///
/// (blocks are not alike: the dim ones are noisier, hence the tail of the
/// worst block). No render's mean signed error over 16 seeds left 0.0008.
/// (name, the mirror scene?, flags, (mean, block) tolerances).
type EmitterRun = (&'static str, bool, Vec<&'static str>, (f64, f64));

fn emitter_runs() -> Vec<EmitterRun> {
    let pt = vec!["--integrator", "pt", "--spp", "256"];
    let sppm = ["--integrator", "sppm", "--iterations", "64"];
    let direct_sppm = [&sppm[..], &["--photons-per-iteration", "20000"]].concat();
    let mirror_sppm = [&sppm[..], &["--photons-per-iteration", "50000"]].concat();
    let pm = ["--integrator", "pm", "--global-photons", "20000"];
    let direct_pm = [&pm[..], &["--spp", "64", "--caustic-photons", "20000"]].concat();
    let mirror_pm = [&pm[..], &["--spp", "4", "--caustic-photons", "400000"]].concat();
    let tol = |seed_sd: f64, block_sd: f64| (5.0 * seed_sd, 8.0 * block_sd);
    vec![
        ("direct-pt", false, pt, tol(0.00049, 0.0047)),
        ("direct-sppm", false, direct_sppm, tol(0.00032, 0.0023)),
        ("direct-pm", false, direct_pm, tol(0.00127, 0.0091)),
        ("mirror-sppm", true, mirror_sppm, tol(0.0042, 0.0178)),
        ("mirror-pm", true, mirror_pm, tol(0.0079, 0.0388)),
    ]
}

/// Each block's signed relative error from the closed form, for the
/// render `name` of the direct (or mirror) scene with `seed`.
fn emitter_errors(name: &str, mirror: bool, flags: &[&str], seed: &str) -> Vec<f64> {
    let (doc, expected) = if mirror {
        let (doc, a, b, l) = mirror_scene();
        let e = expected_blocks(
            MIRROR_CAMERA,
            |x| polygon_irradiance(x, &a, l[0]) + polygon_irradiance(x, &b, l[1]),
            // The grey floor, where the whole of both images is seen.
            |p| p[0] >= 0.35 && p[0] <= 3.3,
        );
        (doc, e)
    } else {
        let (doc, lights) = direct_scene();
        let e = expected_blocks(
            DIRECT_CAMERA,
            |x| {
                lights
                    .iter()
                    .map(|f| polygon_irradiance(x, &f.corners(), f.l))
                    .sum()
            },
            |_| true,
        );
        (doc, e)
    };
    let dir = procs::scratch(&format!("emitters-{name}"));
    let scene = write(&dir, "scene.gltf", &doc);
    let out = dir.join("out.exr");
    let size = [
        "--width",
        "32",
        "--height",
        "16",
        "--workers",
        "1",
        "--seed",
        seed,
    ];
    procs::render(&scene, &out, &[&size[..], flags].concat());
    let blocks = Rgb::read(&out).block_average(BLOCK);
    blocks
        .data
        .iter()
        .zip(&expected)
        .filter_map(|(got, want)| want.map(|w| (got[0] as f64 - w) / w))
        .collect()
}

/// Emitters of unequal triangles and unequal power against Lambert's
/// closed form: next-event estimation and MIS (pt, and the direct light
/// of SPPM and pm) under two fans facing the floor, and photon emission
/// (SPPM's photons, pm's caustic map) from two fans seen only through a
/// mirror.
#[test]
fn unequal_emitters_match_the_closed_form() {
    for (name, mirror, flags, (mean_tol, block_tol)) in emitter_runs() {
        let e = emitter_errors(name, mirror, &flags, "1");
        let mean = e.iter().sum::<f64>() / e.len() as f64;
        let worst = e.iter().fold(0f64, |m, x| m.max(x.abs()));
        assert!(
            mean.abs() <= mean_tol && worst <= block_tol,
            "{name}: mean relative error {mean:+.4} (at most {mean_tol:.4}), worst block {worst:.4} (at most {block_tol:.4})"
        );
    }
}

/// The noise behind `emitter_runs`' tolerances:
/// `SEEDS=1,2,...,16 cargo test --release -p sppm-tests --test transport
/// -- --ignored --nocapture`.
#[test]
#[ignore]
fn measure_emitter_noise() {
    let var = std::env::var("SEEDS").unwrap_or_else(|_| "1,2,3,4".into());
    let seeds: Vec<&str> = var.split(',').collect();
    for (name, mirror, flags, _) in emitter_runs() {
        let all: Vec<Vec<f64>> = seeds
            .iter()
            .map(|seed| emitter_errors(name, mirror, &flags, seed))
            .collect();
        let (n, k) = (all.len() as f64, all[0].len() as f64);
        let mean = all.iter().flatten().sum::<f64>() / (n * k);
        let sd = |xs: &mut dyn Iterator<Item = f64>, m: f64, count: f64| {
            (xs.map(|x| (x - m).powi(2)).sum::<f64>() / (count - 1.0)).sqrt()
        };
        let block_sd = sd(&mut all.iter().flatten().copied(), mean, n * k);
        let means: Vec<f64> = all.iter().map(|v| v.iter().sum::<f64>() / k).collect();
        let seed_sd = sd(&mut means.iter().copied(), mean, n);
        let worst = all.iter().flatten().fold(0f64, |m, e| m.max(e.abs()));
        eprintln!(
            "{name}: mean {mean:+.5}, sd of a seed's mean {seed_sd:.5}, sd of a block {block_sd:.4}, \
             worst / sd {:.1} ({} seeds x {k} blocks)",
            worst / block_sd,
            all.len()
        );
    }
}
