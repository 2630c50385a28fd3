//! Depth of field (and, where the scene animates, motion blur) seen in the
//! image, against the geometry of the effect.

use serde_json::json;
use sppm_tests::gltf::{Mesh, document, facing_quad, write};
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
/// within 0.03, for the path tracer and for SPPM, with the lens given in the
/// camera's extras and on the command line; the pinhole image stays sharp.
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
    let expected = |col: usize| {
        (0..16)
            .map(|s| {
                let x = col as f64 + (s as f64 + 0.5) / 16.0;
                1.0 - beyond((32.0 - x) / r)
            })
            .sum::<f64>()
            / 16.0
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
