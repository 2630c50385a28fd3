//! Shading normals across the integrators: on a room with a coarse smooth
//! sphere (12 segments, 6 rings: its vertex normals tilt up to 15 degrees
//! from its facets), a floor whose normals lean 25 degrees and a
//! normal-mapped back wall, SPPM, PPM and classic photon mapping agree
//! with the path tracer. What the agreement needs is the adjoint correction of the
//! photons' scattering and the shading cosine of their deposits
//! (`worker/src/integrators/photon.rs`, `visible.rs`, docs/design.md,
//! "Shading normals").

use sppm_tests::gltf::{
    Mesh, add_normals, add_uvs, document, inward_box, lambert, png_data_uri, quad, uv_sphere, write,
};
use sppm_tests::image::{Rgb, mae};
use sppm_tests::procs;

/// The room: a grey box [-1, 1]^3 (Lambert 0.7), a 0.6 m square light
/// under its ceiling facing down (emission 8), and a white smooth sphere
/// (Lambert 0.8, radius 0.45) on the floor, seen from just inside the
/// front wall.
fn smooth_room() -> serde_json::Value {
    let y = 0.98;
    let light = quad(
        [-0.3, y, -0.3],
        [0.3, y, -0.3],
        [0.3, y, 0.3],
        [-0.3, y, 0.3],
    );
    let (sphere, normals) = uv_sphere([0.0, -0.55, -0.2], 0.45, 12, 6, false);
    let walls = inward_box(-1.0, 1.0);
    let mut doc = document(
        &[
            Mesh {
                triangles: walls[..2].to_vec(),
                material: lambert([0.7; 3], [0.0; 3]),
            },
            Mesh {
                triangles: [&walls[2..8], &walls[10..]].concat(),
                material: lambert([0.7; 3], [0.0; 3]),
            },
            Mesh {
                triangles: walls[8..10].to_vec(),
                material: lambert([0.7; 3], [0.0; 3]),
            },
            Mesh {
                triangles: light.to_vec(),
                material: lambert([0.0; 3], [8.0; 3]),
            },
            Mesh {
                triangles: sphere,
                material: lambert([0.8; 3], [0.0; 3]),
            },
        ],
        Some(([0.0, 0.0, 0.95], 1.3)),
    );
    add_normals(&mut doc, 4, &normals);
    bump_map(&mut doc, 2, &walls[8..10]);
    let a = 25f32.to_radians();
    add_normals(&mut doc, 0, &[[[a.sin(), a.cos(), 0.0]; 3]; 2]);
    doc
}

/// Gives mesh `mesh` (the back wall, z = -1) a normal map of bumps: a
/// 4 x 4 texture (bilinear, repeated twice across the wall) of normals
/// leaning up to 22 degrees, with MikkTSpace's tangents (no TANGENT).
fn bump_map(doc: &mut serde_json::Value, mesh: usize, tris: &[[[f32; 3]; 3]]) {
    use std::f32::consts::TAU;
    let texels: Vec<[u8; 4]> = (0..16)
        .map(|k| {
            let (i, j) = ((k % 4) as f32, (k / 4) as f32);
            let n = [
                0.4 * (TAU * i / 4.0).sin(),
                0.4 * (TAU * j / 4.0).cos(),
                1.0,
            ];
            let len = n.iter().map(|v| v * v).sum::<f32>().sqrt();
            let b = |v: f32| ((v / len + 1.0) * 0.5 * 255.0).round() as u8;
            [b(n[0]), b(n[1]), b(n[2]), 255]
        })
        .collect();
    doc["images"] = serde_json::json!([{"uri": png_data_uri(4, 4, &texels)}]);
    doc["textures"] = serde_json::json!([{"source": 0}]);
    doc["materials"][mesh]["normalTexture"] = serde_json::json!({"index": 0});
    let uvs: Vec<[[f32; 2]; 3]> = tris
        .iter()
        .map(|t| t.map(|p| [p[0] + 1.0, 1.0 - p[1]]))
        .collect();
    add_uvs(doc, mesh, &uvs);
}

/// The mean absolute difference of 8 x 8 block averages from the path
/// tracer's (1,024 samples a pixel, seeds 31 and 32), each integrator's
/// two seeds averaged, at 64 x 64. Measured with the normal-mapped back
/// wall and seed pairs 31-32, 41-42, 43-44, 45-46 (`sppm` 128 iterations,
/// `ppm` 64, `pm` 2 samples a pixel): SPPM 0.00265, 0.00260, 0.00205,
/// 0.00247, PPM 0.00134, 0.00117, 0.00099, 0.00134, pm 0.00179, 0.00176,
/// 0.00152, 0.00194. Asked: under the mean + 4 sd, 0.0036, 0.0019 and
/// 0.0025. Without the photons' adjoint correction and the deposits'
/// shading cosine (one run, seeds 31-32, before the map) they were
/// 0.00795, 0.00754 and 0.00465, which all three bounds refuse.
#[test]
fn the_integrators_agree_on_smooth_normals() {
    let dir = procs::scratch("shading");
    let scene = write(&dir, "smooth-room.gltf", &smooth_room());
    let size = ["--width", "64", "--height", "64"];
    let pair = |name: &str, args: &[&str]| -> [Rgb; 2] {
        ["31", "32"].map(|seed| {
            let out = dir.join(format!("{name}-{seed}.exr"));
            procs::render(&scene, &out, &[&size[..], args, &["--seed", seed]].concat());
            Rgb::read(&out)
        })
    };
    let pt = pair("pt", &["--integrator", "pt", "--spp", "1024"]);
    let sppm = pair("sppm", &["--iterations", "128"]);
    let ppm = pair("ppm", &["--integrator", "ppm", "--iterations", "64"]);
    let pm = pair("pm", &["--integrator", "pm", "--spp", "2"]);
    let blocks = |x: &[Rgb; 2]| x[0].average(&x[1]).block_average(8);
    let (s, p, m) = (
        mae(&blocks(&sppm), &blocks(&pt)),
        mae(&blocks(&ppm), &blocks(&pt)),
        mae(&blocks(&pm), &blocks(&pt)),
    );
    let mean = |x: &[Rgb; 2]| x[0].average(&x[1]).channel_means()[0];
    eprintln!(
        "block mean absolute difference from pt: sppm {s:.5}, ppm {p:.5}, pm {m:.5}; means pt {:.4} sppm {:.4} ppm {:.4} pm {:.4}",
        mean(&pt),
        mean(&sppm),
        mean(&ppm),
        mean(&pm)
    );
    assert!(s < 0.0036, "sppm differs from pt by {s}");
    assert!(p < 0.0019, "ppm differs from pt by {p}");
    assert!(m < 0.0025, "pm differs from pt by {m}");
}
