//! Depth of field and motion blur on lit diffuse scenes, where the
//! photon integrators' photons take part: a room corner lit by a point
//! light, a white panel in front of the back wall casting a shadow.

use serde_json::{Value, json};
use sppm_tests::gltf::{
    Mesh, add_buffer, add_punctual_light, document, facing_quad, lambert, quad, write,
};
use sppm_tests::image::{Rgb, mae};
use sppm_tests::procs;
use std::path::Path;

/// The panel's x and the camera's y at shutter time t in [0, 1].
fn panel_x(t: f64) -> f64 {
    -0.8 + 1.6 * t
}
fn camera_y(t: f64) -> f64 {
    0.4 * t
}

/// Floor (y = -1) and back wall (z = -7), grey; a white panel 0.8 m wide at
/// z = -4 on node 1 (at `panel` x); the camera on node 2 (at `camera` y),
/// yfov 0.8; a point light (20 W/sr) up and to the right.
fn room(panel: f64, camera: f64) -> Value {
    let mut walls = Vec::new();
    walls.extend(quad(
        [-3.0, -1.0, -1.0],
        [3.0, -1.0, -1.0],
        [3.0, -1.0, -7.0],
        [-3.0, -1.0, -7.0],
    ));
    walls.extend(quad(
        [-3.0, -1.0, -7.0],
        [3.0, -1.0, -7.0],
        [3.0, 3.0, -7.0],
        [-3.0, 3.0, -7.0],
    ));
    let mut doc = document(
        &[
            Mesh {
                triangles: walls,
                material: lambert([0.6; 3], [0.0; 3]),
            },
            Mesh {
                triangles: facing_quad(-4.0, 0.4),
                material: lambert([0.8; 3], [0.0; 3]),
            },
        ],
        Some(([0.0, 0.0, 0.0], 0.8)),
    );
    doc["nodes"][1]["translation"] = json!([panel, 0.0, 0.0]);
    doc["nodes"][2]["translation"] = json!([0.0, camera, 0.0]);
    add_punctual_light(
        &mut doc,
        json!({"type": "point", "intensity": 20.0}),
        [1.0, 2.0, -2.0],
        [0.0, 0.0, 0.0, 1.0],
    );
    doc
}

/// The room with the panel and the camera moving (LINEAR, seconds 0 to 1)
/// from their time-0 to their time-1 places.
fn moving_room() -> Value {
    let mut doc = room(panel_x(0.0), camera_y(0.0));
    let mut bytes: Vec<u8> = Vec::new();
    for v in [0f32, 1.0] {
        bytes.extend_from_slice(&v.to_le_bytes());
    }
    let (p0, p1, c0, c1) = (panel_x(0.0), panel_x(1.0), camera_y(0.0), camera_y(1.0));
    for v in [p0, 0.0, 0.0, p1, 0.0, 0.0, 0.0, c0, 0.0, 0.0, c1, 0.0] {
        bytes.extend_from_slice(&(v as f32).to_le_bytes());
    }
    let buffer = add_buffer(&mut doc, &bytes);
    let views = doc["bufferViews"].as_array().unwrap().len();
    doc["bufferViews"].as_array_mut().unwrap().extend([
        json!({"buffer": buffer, "byteOffset": 0, "byteLength": 8}),
        json!({"buffer": buffer, "byteOffset": 8, "byteLength": 24}),
        json!({"buffer": buffer, "byteOffset": 32, "byteLength": 24}),
    ]);
    let accs = doc["accessors"].as_array().unwrap().len();
    doc["accessors"].as_array_mut().unwrap().extend([
        json!({"bufferView": views, "componentType": 5126, "count": 2, "type": "SCALAR", "min": [0.0], "max": [1.0]}),
        json!({"bufferView": views + 1, "componentType": 5126, "count": 2, "type": "VEC3"}),
        json!({"bufferView": views + 2, "componentType": 5126, "count": 2, "type": "VEC3"}),
    ]);
    doc["animations"] = json!([{
        "samplers": [
            {"input": accs, "output": accs + 1, "interpolation": "LINEAR"},
            {"input": accs, "output": accs + 2, "interpolation": "LINEAR"}
        ],
        "channels": [
            {"sampler": 0, "target": {"node": 1, "path": "translation"}},
            {"sampler": 1, "target": {"node": 2, "path": "translation"}}
        ]
    }]);
    doc
}

fn render(scene: &Path, out: &Path, args: &[&str]) -> Rgb {
    procs::render(
        scene,
        out,
        &[&["--width", "32", "--height", "32"][..], args].concat(),
    );
    Rgb::read(out)
}

/// The mean of `images`, pixel by pixel.
fn mean_of(images: &[Rgb]) -> Rgb {
    let mut m = images[0].clone();
    for (i, p) in m.data.iter_mut().enumerate() {
        for (c, v) in p.iter_mut().enumerate() {
            *v = images.iter().map(|im| im.data[i][c]).sum::<f32>() / images.len() as f32;
        }
    }
    m
}

/// Seeds of the renders compared (the figures in the comments were
/// measured with others).
const SEED: &str = "58";

/// Motion blur with photons: the panel moves 1.6 m across the room and the
/// camera rises 0.4 m over the shutter, so the panel, its lit face and its
/// shadow on the back wall smear. SPPM with `--shutter 0,1` (one time an
/// iteration, photons traced at that time) against a ground truth made
/// without any motion blur code: the path tracer's renders of 16 static
/// scenes, the panel and the camera placed at the times (i + 0.5) / 16,
/// averaged. Compared as the mean absolute difference of 4 x 4 block
/// averages (see the assertion for the measured values); the same SPPM
/// render without the shutter (everything at time 0) must be far off.
#[test]
fn lit_motion_blur_matches_averaged_still_frames() {
    let dir = procs::scratch("lit-motion");
    let frames: Vec<Rgb> = (0..16)
        .map(|i| {
            let t = (i as f64 + 0.5) / 16.0;
            let scene = write(
                &dir,
                &format!("still-{i}.gltf"),
                &room(panel_x(t), camera_y(t)),
            );
            render(
                &scene,
                &dir.join(format!("still-{i}.exr")),
                &[
                    "--integrator",
                    "pt",
                    "--spp",
                    "256",
                    "--seed",
                    &format!("{}", 100 + i),
                ],
            )
        })
        .collect();
    let truth = mean_of(&frames).block_average(4);
    let scene = write(&dir, "moving.gltf", &moving_room());
    let sppm = |name: &str, extra: &[&str]| {
        render(
            &scene,
            &dir.join(name),
            &[
                &[
                    "--iterations",
                    "256",
                    "--photons-per-iteration",
                    "4096",
                    "--seed",
                    SEED,
                ][..],
                extra,
            ]
            .concat(),
        )
        .block_average(4)
    };
    let blurred = mae(&sppm("blurred.exr", &["--shutter", "0,1"]), &truth);
    let still = mae(&sppm("still.exr", &[]), &truth);
    eprintln!(
        "lit motion blur: sppm {blurred:.5} from the averaged frames; without the shutter {still:.5}"
    );
    // Measured on main at 944e092 with seeds 51 to 57: 0.00246 to 0.00315
    // (mean 0.00275, sd 0.00026); a second ground truth (other seeds)
    // differs from the first by 0.00024. Asked: under the mean + 4 sd.
    // Without the shutter: 0.042.
    assert!(
        blurred < 0.0038,
        "sppm's motion blur is {blurred} from the averaged frames"
    );
    assert!(
        still > 4.0 * 0.0038,
        "without the shutter only {still} from the averaged frames"
    );
}

/// Depth of field with photons: the room still, the camera's lens (radius
/// 0.5 m, focused at 2 m) blurring the panel (by some 5 pixels), its
/// shadow and the back wall (7). SPPM and pm against the path tracer (1024 spp),
/// as the mean absolute difference of 4 x 4 block averages (see the
/// assertions for the measured values); SPPM without the lens must be far
/// off.
#[test]
fn lit_depth_of_field_agrees_with_the_path_tracer() {
    let dir = procs::scratch("lit-dof");
    let mut doc = room(0.0, 0.0);
    doc["cameras"][0]["extras"] = json!({"aperture_radius": 0.5, "focus_distance": 2.0});
    let scene = write(&dir, "lens.gltf", &doc);
    let pinhole = write(&dir, "pinhole.gltf", &room(0.0, 0.0));
    let pt = render(
        &scene,
        &dir.join("pt.exr"),
        &["--integrator", "pt", "--spp", "1024", "--seed", "150"],
    )
    .block_average(4);
    let sppm_args = [
        "--iterations",
        "256",
        "--photons-per-iteration",
        "4096",
        "--seed",
        SEED,
    ];
    let sppm = mae(
        &render(&scene, &dir.join("sppm.exr"), &sppm_args).block_average(4),
        &pt,
    );
    let pm = mae(
        &render(
            &scene,
            &dir.join("pm.exr"),
            &["--integrator", "pm", "--spp", "16", "--seed", SEED],
        )
        .block_average(4),
        &pt,
    );
    let sharp = mae(
        &render(&pinhole, &dir.join("sharp.exr"), &sppm_args).block_average(4),
        &pt,
    );
    eprintln!(
        "lit depth of field: sppm {sppm:.5}, pm {pm:.5} from pt; sppm without the lens {sharp:.5}"
    );
    // Measured on main at 944e092 with seeds 51 to 56: SPPM 0.00197 to
    // 0.00246 (mean 0.00220, sd 0.00019), pm 0.00342 to 0.00423 (mean
    // 0.00383, sd 0.00033); a second path-traced image differs by 0.00087;
    // SPPM without the lens by 0.032. Asked: under the mean + 4 sd.
    assert!(sppm < 0.0030, "sppm's depth of field is {sppm} from pt's");
    assert!(pm < 0.0052, "pm's depth of field is {pm} from pt's");
    assert!(
        sharp > 4.0 * 0.0030,
        "without the lens only {sharp} from pt's"
    );
}
