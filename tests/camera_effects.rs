//! Depth of field (and, where the scene animates, motion blur) seen in the
//! image, against the geometry of the effect.

use serde_json::json;
use sppm_tests::gltf::{Mesh, add_buffer, document, facing_quad, write};
use sppm_tests::image::Rgb;
use sppm_tests::procs;

/// Fraction of a unit disk beyond a chord at signed distance t from its centre.
fn beyond(t: f64) -> f64 {
    let t = t.clamp(-1.0, 1.0);
    (t.acos() - t * (1.0 - t * t).sqrt()) / std::f64::consts::PI
}

/// An emissive half-plane (x < 0) at depth 4, seen by a camera focused at
/// depth 2 through an aperture of radius 0.2: a point at depth z spreads
/// over a disk of radius A (1 - F / z) on the focal plane, here 0.1 m, which
/// is 6.27 pixels at 64 x 64 with yfov 0.5. The row-averaged edge profile
/// must follow that disk's blur of a step (box-filtered over each pixel)
/// within 0.03 in every column, for the path tracer and for SPPM, with the
/// lens given in the camera's extras and on the command line; the pinhole
/// image stays sharp. The radius that fits the profile best must be the
/// circle of confusion's within 1.3%: measured with seeds 4 to 8 on main at
/// 944e092, it was 6.264-6.277 pixels for pt and 6.238-6.282 for SPPM
/// (standard deviation 0.005 and 0.02 against 6.266), and 1.3% is 4 of
/// SPPM's. (The column bound alone would let a radius 9% off pass.)
#[test]
fn depth_of_field_blurs_an_edge_by_the_circle_of_confusion() {
    let dir = procs::scratch("dof");
    let mut doc = document(
        &[Mesh {
            triangles: facing_quad(-4.0, 10.0)
                .into_iter()
                .map(|t| t.map(|p| [p[0] - 10.0, p[1], p[2]]))
                .collect(),
            material: json!({"pbrMetallicRoughness": {"baseColorFactor": [0.0, 0.0, 0.0, 1.0], "metallicFactor": 0.0},
                "emissiveFactor": [1.0, 1.0, 1.0]}),
        }],
        Some(([0.0, 0.0, 0.0], 0.5)),
    );
    let pinhole = write(&dir, "pinhole.gltf", &doc);
    doc["cameras"][0]["extras"] = json!({"aperture_radius": 0.2, "focus_distance": 2.0});
    let lens = write(&dir, "lens.gltf", &doc);
    let r = 0.2 * (1.0 - 2.0 / 4.0) / 2.0 * 64.0 / (2.0 * 0.25f64.tan());
    let blurred = |col: usize, r: f64| {
        (0..16)
            .map(|s| {
                let x = col as f64 + (s as f64 + 0.5) / 16.0;
                1.0 - beyond((32.0 - x) / r)
            })
            .sum::<f64>()
            / 16.0
    };
    let expected = |col: usize| blurred(col, r);
    // The blur radius that fits a profile best (least squares, to 0.001
    // pixel over 3 to 10 pixels).
    let fit = |p: &[f64]| -> f64 {
        let cost = |r: f64| {
            p.iter()
                .enumerate()
                .map(|(x, v)| (v - blurred(x, r)).powi(2))
                .sum::<f64>()
        };
        (3000..10000)
            .map(|i| i as f64 / 1000.0)
            .min_by(|a, b| cost(*a).total_cmp(&cost(*b)))
            .unwrap()
    };
    let profile = |img: &Rgb| -> Vec<f64> {
        (0..64)
            .map(|x| (0..64).map(|y| img.at(x, y)[1] as f64).sum::<f64>() / 64.0)
            .collect()
    };
    let base = ["--width", "64", "--height", "64", "--seed", "4"];
    let cases: [(&str, &std::path::Path, Vec<&str>); 3] = [
        (
            "pt, lens from the extras",
            &lens,
            vec!["--integrator", "pt", "--spp", "256"],
        ),
        (
            "pt, lens from the command line",
            &pinhole,
            vec![
                "--integrator",
                "pt",
                "--spp",
                "256",
                "--aperture",
                "0.2",
                "--focus-distance",
                "2",
            ],
        ),
        (
            "sppm, lens from the extras",
            &lens,
            vec!["--iterations", "256", "--photons-per-iteration", "64"],
        ),
    ];
    for (name, scene, args) in cases {
        let out = dir.join(format!("{}.exr", name.replace([' ', ','], "-")));
        let o = procs::sppm()
            .arg("render")
            .arg(scene)
            .arg("--out")
            .arg(&out)
            .arg("--quiet")
            .args(base)
            .args(&args)
            .output()
            .unwrap();
        assert!(o.status.success(), "{name}: {}", procs::stderr(&o));
        let p = profile(&Rgb::read(&out));
        let r_fit = fit(&p);
        eprintln!("{name}: blur radius {r_fit:.3} pixels, expected {r:.3}");
        assert!(
            (r_fit / r - 1.0).abs() < 0.013,
            "{name}: the edge is blurred over {r_fit:.3} pixels, the circle of confusion is {r:.3}"
        );
        for (x, v) in p.iter().enumerate() {
            assert!(
                (v - expected(x)).abs() < 0.03,
                "{name}: column {x} is {v:.3}, the disk blur gives {:.3}",
                expected(x)
            );
        }
    }
    // Without the lens the step is sharp: one partial column at most.
    let out = dir.join("pinhole.exr");
    let o = procs::sppm()
        .arg("render")
        .arg(&pinhole)
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .args(base)
        .args(["--integrator", "pt", "--spp", "16"])
        .output()
        .unwrap();
    assert!(o.status.success());
    let p = profile(&Rgb::read(&out));
    assert!(
        p.iter().filter(|v| **v > 0.02 && **v < 0.98).count() <= 1,
        "pinhole edge is not sharp: {p:?}"
    );
}

/// An emissive square 0.4 m wide at depth 4, its node moving from x = -0.5
/// to x = +0.5 (LINEAR) over animation seconds 0..1, rendered by SPPM with
/// `--shutter 0,1`: one time per iteration. The square's image is 12.5
/// pixels wide and moves 31.3 pixels, so the smear spans 43.9 pixels centred
/// on column 32 and, where every time covers less than the square's width,
/// is lit 0.4 of the time. Without a shutter the square sits sharp at its
/// time-0 place. The image's total is the square's area either way.
#[test]
fn motion_blur_smears_a_moving_object_over_its_path() {
    let dir = procs::scratch("motion");
    let mut doc = document(
        &[Mesh {
            triangles: facing_quad(-4.0, 0.2),
            material: json!({"pbrMetallicRoughness": {"baseColorFactor": [0.0, 0.0, 0.0, 1.0], "metallicFactor": 0.0},
                "emissiveFactor": [1.0, 1.0, 1.0]}),
        }],
        Some(([0.0, 0.0, 0.0], 0.5)),
    );
    let mut anim: Vec<u8> = Vec::new();
    for t in [0f32, 1.0] {
        anim.extend_from_slice(&t.to_le_bytes());
    }
    for x in [-0.5f32, 0.0, 0.0, 0.5, 0.0, 0.0] {
        anim.extend_from_slice(&x.to_le_bytes());
    }
    let buffer = add_buffer(&mut doc, &anim);
    let views = doc["bufferViews"].as_array().unwrap().len();
    doc["bufferViews"].as_array_mut().unwrap().extend([
        json!({"buffer": buffer, "byteOffset": 0, "byteLength": 8}),
        json!({"buffer": buffer, "byteOffset": 8, "byteLength": 24}),
    ]);
    let accs = doc["accessors"].as_array().unwrap().len();
    doc["accessors"].as_array_mut().unwrap().extend([
        json!({"bufferView": views, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0], "max": [1.0]}),
        json!({"bufferView": views + 1, "componentType": 5126, "count": 2, "type": "VEC3"}),
    ]);
    doc["animations"] = json!([{
        "samplers": [{"input": accs, "output": accs + 1, "interpolation": "LINEAR"}],
        "channels": [{"sampler": 0, "target": {"node": 0, "path": "translation"}}]
    }]);
    let scene = write(&dir, "moving.gltf", &doc);
    let base = [
        "--width",
        "64",
        "--height",
        "64",
        "--photons-per-iteration",
        "64",
        "--seed",
        "2",
    ];
    let run = |name: &str, extra: &[&str]| {
        let out = dir.join(name);
        let o = procs::sppm()
            .arg("render")
            .arg(&scene)
            .arg("--out")
            .arg(&out)
            .arg("--quiet")
            .args(base)
            .args(extra)
            .output()
            .unwrap();
        assert!(o.status.success(), "{name}: {}", procs::stderr(&o));
        Rgb::read(&out)
    };
    let row = |img: &Rgb| -> Vec<f64> { (0..64).map(|x| img.at(x, 32)[0] as f64).collect() };
    let total = |img: &Rgb| img.data.iter().map(|p| p[0] as f64).sum::<f64>();
    let px_per_m = 64.0 / (2.0 * 4.0 * 0.25f64.tan());
    let area = (0.4 * px_per_m) * (0.4 * px_per_m);

    let still = run("still.exr", &["--iterations", "4"]);
    let r = row(&still);
    let lit: Vec<usize> = (0..64).filter(|&x| r[x] > 0.5).collect();
    let centre = 32.0 - 0.5 * px_per_m;
    assert!(
        (lit[0] as f64 - (centre - 0.2 * px_per_m)).abs() <= 1.0
            && (*lit.last().unwrap() as f64 - (centre + 0.2 * px_per_m)).abs() <= 1.0,
        "the still square is not at its time-0 place: lit columns {lit:?}"
    );
    assert!(
        (total(&still) - area).abs() < 0.02 * area,
        "still total {} vs area {area}",
        total(&still)
    );

    let blurred = run("blurred.exr", &["--iterations", "256", "--shutter", "0,1"]);
    let r = row(&blurred);
    let seen: Vec<usize> = (0..64).filter(|&x| r[x] > 0.0).collect();
    let half = 0.5 * (1.0 + 0.4) * px_per_m;
    assert!(
        (seen[0] as f64 - (32.0 - half)).abs() <= 1.5
            && (*seen.last().unwrap() as f64 - (32.0 + half)).abs() <= 1.5,
        "the smear spans columns {:?}..{:?}, expected {:.1}..{:.1}",
        seen.first(),
        seen.last(),
        32.0 - half,
        32.0 + half
    );
    let plateau: Vec<f64> = (27..37).map(|x| r[x]).collect();
    let mean = plateau.iter().sum::<f64>() / plateau.len() as f64;
    assert!(
        (mean - 0.4).abs() < 0.05,
        "the smear's middle is lit {mean:.3} of the time, expected 0.4"
    );
    assert!(
        (total(&blurred) - area).abs() < 0.03 * area,
        "blurred total {} vs area {area}",
        total(&blurred)
    );
}
