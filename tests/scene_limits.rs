//! Scenes whose values are finite in the file but not through the
//! transport (issue 45, classes 2 and 3): a light whose power passes f32's
//! range was dropped as if there were none ("the scene has no light"), and
//! a scene with nothing to render (no triangles, a mesh under an all-zero
//! matrix, everything scaled by 1e-30) was blamed on the worker ("answered
//! a scene no scene can be: scene_diameter 0"). Each is refused with one
//! line naming the file and what is wrong with it, for every integrator.

use serde_json::json;
use sppm_tests::gltf::{add_punctual_light, write};
use sppm_tests::procs;
use sppm_tests::refusal::{assert_clear_error, run, triangle_scene};

/// A light of 3e38 W/sr (finite in f32, its 4 pi x intensity not), an
/// emission of 1e30 W/m^2/sr, an emitter whose area makes its power pass
/// 1e20 W, a directional light whose power on the scene's disk does: each
/// refused by name, not turned into "no light".
#[test]
fn a_light_whose_power_f32_cannot_hold_is_refused_by_name() {
    let dir = procs::scratch("limits-lights");
    let mut doc = triangle_scene();
    add_punctual_light(
        &mut doc,
        json!({"type": "point", "intensity": 3e38}),
        [0.0, 0.0, -1.0],
        [0.0, 0.0, 0.0, 1.0],
    );
    assert_clear_error(
        &write(&dir, "point.gltf", &doc),
        "light 0: its colour x intensity reaches 3.000e38 W/sr, more than the 1e20 a light may give",
    );

    let mut doc = triangle_scene();
    doc["extensionsUsed"]
        .as_array_mut()
        .unwrap()
        .push(json!("KHR_materials_emissive_strength"));
    doc["materials"][0]["extensions"] =
        json!({"KHR_materials_emissive_strength": {"emissiveStrength": 1e30}});
    assert_clear_error(
        &write(&dir, "strength.gltf", &doc),
        "material 0: emission: its colour x intensity reaches 1.000e30 W/m^2/sr",
    );

    // Radiance 1e14 (allowed) over a triangle of 2e12 m^2: pi x 2e26 W.
    let mut doc = triangle_scene();
    doc["materials"][0]["emissiveFactor"] = json!([1.0, 1.0, 1.0]);
    doc["materials"][0]["extensions"] =
        json!({"KHR_materials_emissive_strength": {"emissiveStrength": 1e14}});
    doc["extensionsUsed"]
        .as_array_mut()
        .unwrap()
        .push(json!("KHR_materials_emissive_strength"));
    doc["nodes"][0]["scale"] = json!([1e6, 1e6, 1.0]);
    assert_clear_error(
        &write(&dir, "area.gltf", &doc),
        "material 0: its emissive triangles give",
    );

    let mut doc = triangle_scene();
    add_punctual_light(
        &mut doc,
        json!({"type": "directional", "intensity": 1e19}),
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    );
    doc["nodes"][0]["scale"] = json!([10.0, 10.0, 1.0]);
    assert_clear_error(&write(&dir, "sun.gltf", &doc), "light 0: its power is");

    // A bright light that f32 carries still renders.
    let mut doc = triangle_scene();
    add_punctual_light(
        &mut doc,
        json!({"type": "point", "intensity": 1e18}),
        [0.0, 0.0, -1.0],
        [0.0, 0.0, 0.0, 1.0],
    );
    let bright = write(&dir, "bright.gltf", &doc);
    let (ok, err) = run(&bright, &dir.join("bright.exr"), &[]);
    assert!(ok, "a light of 1e18 W/sr was refused: {err}");
}

/// Nothing to render: refused as the file's fault, in the same words for
/// every integrator, never as a worker's.
#[test]
fn a_scene_with_nothing_to_render_is_refused_as_the_files_fault() {
    let dir = procs::scratch("limits-empty");
    let mut empty = triangle_scene();
    let nodes = empty["nodes"].as_array_mut().unwrap();
    nodes[0] = json!({"name": "no mesh"});
    let mut zero = triangle_scene();
    zero["nodes"][0]["matrix"] = json!(vec![0.0; 16]);
    let mut tiny = triangle_scene();
    tiny["nodes"][0]["scale"] = json!([1e-30, 1e-30, 1e-30]);
    let mut far = triangle_scene();
    far["nodes"][0]["translation"] = json!([1e7, 0.0, 0.0]);
    let cases = [
        ("empty.gltf", empty, "it has no geometry"),
        (
            "zero.gltf",
            zero,
            "node 0: its transform collapses its mesh to a point or a line",
        ),
        (
            "tiny.gltf",
            tiny,
            "all 1 of its triangles have zero area in f32: the scene is smaller than f32 resolves",
        ),
        (
            "far.gltf",
            far,
            "m from the origin: f32 has fewer than 8 steps across it there",
        ),
    ];
    for (name, doc, says) in &cases {
        let scene = write(&dir, name, doc);
        assert_clear_error(&scene, says);
        for integrator in ["ppm", "pm", "pt"] {
            let out = dir.join(format!("{name}-{integrator}.exr"));
            let (ok, err) = run(&scene, &out, &["--integrator", integrator]);
            assert!(!ok && err.contains(says), "{integrator} on {name}: {err}");
            assert!(!err.contains("worker"), "{integrator} on {name}: {err}");
        }
    }
}
