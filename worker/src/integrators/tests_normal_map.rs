//! Normal maps (glTF's normalTexture) against closed forms and against the
//! same normals baked into the geometry: a wall whose map tilts its left
//! half 30 degrees to +X (right) and its right half 30 degrees to +Y (up
//! the image), under a distant light, is albedo / pi * E * (l . n) at each
//! pixel, with n the texel's normal, for the path tracer and SPPM's direct
//! light alike, whether the tangents are the file's or MikkTSpace's.

use super::pt::tests::scene_from_json;
use super::pt::{PtSettings, pixel_sample};
use super::sppm::{IterationSettings, camera_pass};
use glam::{Quat, Vec3};
use serde_json::{Value, json};
use sppm_tests::gltf::{
    Mesh, add_attribute, add_normals, add_punctual_light, add_uvs, document, lambert, png_data_uri,
    quad,
};

const ALBEDO: f32 = 0.5;
const E: f32 = 2.0;
const TILT: f32 = 30.0;

/// Towards the light: up, right and towards the camera.
fn l() -> Vec3 {
    Vec3::new(0.3, 0.5, 1.0).normalize()
}

/// The two tilted normals, exact: left half, right half.
fn normals() -> [Vec3; 2] {
    let (s, c) = TILT.to_radians().sin_cos();
    [Vec3::new(s, 0.0, c), Vec3::new(0.0, s, c)]
}

/// A normal as a texel encodes it (c = (n + 1) / 2, 8 bits), and back.
fn texel(n: Vec3) -> [u8; 4] {
    let b = |v: f32| ((v + 1.0) * 0.5 * 255.0).round() as u8;
    [b(n.x), b(n.y), b(n.z), 255]
}
fn decoded(n: Vec3) -> Vec3 {
    let t = texel(n);
    (Vec3::new(t[0] as f32, t[1] as f32, t[2] as f32) / 255.0 * 2.0 - Vec3::ONE).normalize()
}

fn light(doc: &mut Value) {
    let q = Quat::from_rotation_arc(Vec3::NEG_Z, -l());
    add_punctual_light(
        doc,
        json!({"type": "directional", "intensity": E}),
        [0.0, 0.0, 0.0],
        [q.x, q.y, q.z, q.w],
    );
}

/// The wall z = -2, x and y in [-1, 1], u = (x + 1) / 2 and v = (1 - y) / 2
/// (v down the image, as glTF has it), its map a 2 x 1 texture (nearest);
/// with the file's own tangents (+X, w = 1) when `tangents`.
fn mapped_wall(tangents: bool) -> Value {
    let mut doc = document(
        &[Mesh {
            triangles: quad(
                [-1.0, -1.0, -2.0],
                [1.0, -1.0, -2.0],
                [1.0, 1.0, -2.0],
                [-1.0, 1.0, -2.0],
            )
            .to_vec(),
            material: lambert([ALBEDO; 3], [0.0; 3]),
        }],
        Some(([0.0, 0.0, 0.0], 0.6)),
    );
    add_uvs(
        &mut doc,
        0,
        &[
            [[0.0, 1.0], [1.0, 1.0], [1.0, 0.0]],
            [[0.0, 1.0], [1.0, 0.0], [0.0, 0.0]],
        ],
    );
    let [left, right] = normals();
    doc["images"] = json!([{"uri": png_data_uri(2, 1, &[texel(left), texel(right)])}]);
    doc["samplers"] = json!([{"magFilter": 9728, "wrapS": 33071, "wrapT": 33071}]);
    doc["textures"] = json!([{"source": 0, "sampler": 0}]);
    doc["materials"][0]["normalTexture"] = json!({"index": 0});
    if tangents {
        add_normals(&mut doc, 0, &[[[0.0, 0.0, 1.0]; 3]; 2]);
        add_attribute(
            &mut doc,
            0,
            "TANGENT",
            "VEC4",
            &[1.0, 0.0, 0.0, 1.0].repeat(6),
            6,
        );
    }
    light(&mut doc);
    doc
}

/// The same wall as two quads whose NORMALs are the two tilts.
fn baked_wall() -> Value {
    let [left, right] = normals();
    let mut doc = document(
        &[
            Mesh {
                triangles: quad(
                    [-1.0, -1.0, -2.0],
                    [0.0, -1.0, -2.0],
                    [0.0, 1.0, -2.0],
                    [-1.0, 1.0, -2.0],
                )
                .to_vec(),
                material: lambert([ALBEDO; 3], [0.0; 3]),
            },
            Mesh {
                triangles: quad(
                    [0.0, -1.0, -2.0],
                    [1.0, -1.0, -2.0],
                    [1.0, 1.0, -2.0],
                    [0.0, 1.0, -2.0],
                )
                .to_vec(),
                material: lambert([ALBEDO; 3], [0.0; 3]),
            },
        ],
        Some(([0.0, 0.0, 0.0], 0.6)),
    );
    add_normals(&mut doc, 0, &[[left.to_array(); 3]; 2]);
    add_normals(&mut doc, 1, &[[right.to_array(); 3]; 2]);
    light(&mut doc);
    doc
}

/// The path tracer's radiance at pixel (x, y) of a 16 x 16 image (the
/// wall fills it), 4 paths.
fn pt(scene: &crate::scene::Scene, x: u32, y: u32) -> f32 {
    let s = PtSettings {
        width: 16,
        height: 16,
        spp: 4,
        seed: 3,
        max_depth: 0,
        lens: Default::default(),
    };
    (0..s.spp)
        .map(|k| pixel_sample(scene, &s, x, y, k).x)
        .sum::<f32>()
        / s.spp as f32
}

#[test]
fn a_normal_mapped_wall_is_the_wall_with_its_normals_baked() {
    let lambert = |n: Vec3| ALBEDO / std::f32::consts::PI * E * l().dot(n);
    let [left, right] = normals();
    let baked = scene_from_json("baked.gltf", &baked_wall());
    for tangents in [false, true] {
        let scene = scene_from_json("mapped.gltf", &mapped_wall(tangents));
        assert!(!scene.tri_tangents.is_empty());
        for y in 0..16 {
            // Columns 0-6 and 9-15 lie wholly on one half.
            for (cols, n) in [(0..7, left), (9..16, right)] {
                for x in cols {
                    let (m, b) = (pt(&scene, x, y), pt(&baked, x, y));
                    let want = lambert(decoded(n));
                    assert!(
                        (m / want - 1.0).abs() < 1e-4,
                        "({x}, {y}) tangents {tangents}: {m} vs {want}"
                    );
                    // The texel's 8 bits are all that differ from the baked normal.
                    assert!(
                        (m / b - 1.0).abs() < 0.01,
                        "({x}, {y}): mapped {m}, baked {b}"
                    );
                    assert!((b / lambert(n) - 1.0).abs() < 1e-4);
                }
            }
        }
        // SPPM's direct light at its visible points: the same.
        let s = IterationSettings {
            width: 16,
            height: 16,
            seed: 3,
            ..Default::default()
        };
        let (_, ld) = camera_pass(&scene, &s, 0, 0, 0..s.height);
        for (i, c) in ld.chunks_exact(3).enumerate() {
            let x = i as u32 % 16;
            let n = match x {
                0..7 => left,
                9..16 => right,
                _ => continue,
            };
            let want = lambert(decoded(n));
            assert!(
                (c[0] / want - 1.0).abs() < 1e-4,
                "sppm ({x}): {} vs {want}",
                c[0]
            );
        }
    }
    // The map's +Y is up the image: read with v as glTF stores it (down),
    // the right half would lean down, where the light is 2.2 times dimmer.
    let down = Vec3::new(0.0, -right.y, right.z);
    assert!(lambert(down) < 0.7 * lambert(right));
}

/// The map's scale multiplies x and y (0: the unmapped normal), its
/// KHR_texture_transform moves it like any texture's (an offset of half
/// the image swaps the halves), and a TANGENT of the wrong kind is
/// refused by name.
#[test]
fn the_maps_scale_and_transform_apply_and_bad_tangents_are_refused() {
    let lambert = |n: Vec3| ALBEDO / std::f32::consts::PI * E * l().dot(n);
    let mut flat = mapped_wall(false);
    flat["materials"][0]["normalTexture"]["scale"] = json!(0.0);
    let scene = scene_from_json("flat.gltf", &flat);
    let (m, want) = (pt(&scene, 3, 3), lambert(Vec3::Z));
    assert!((m / want - 1.0).abs() < 1e-4, "{m} vs {want}");

    let mut moved = mapped_wall(false);
    moved["materials"][0]["normalTexture"]["extensions"] =
        json!({"KHR_texture_transform": {"offset": [0.5, 0.0]}});
    let scene = scene_from_json("moved.gltf", &moved);
    let (m, want) = (pt(&scene, 3, 3), lambert(decoded(normals()[1])));
    assert!((m / want - 1.0).abs() < 1e-4, "{m} vs {want}");

    let mut bad = mapped_wall(true);
    let tangent = bad["meshes"][0]["primitives"][0]["attributes"]["TANGENT"]
        .as_u64()
        .unwrap() as usize;
    bad["accessors"][tangent]["type"] = json!("VEC3");
    let err = crate::scene::Scene::from_bundle(&sppm_proto::pb::SceneBundle {
        main_name: "bad.gltf".into(),
        main: serde_json::to_vec(&bad).unwrap().into(),
        files: vec![],
    })
    .err()
    .expect("refused")
    .to_string();
    assert!(
        err.contains("mesh 0") && err.contains("TANGENT accessor"),
        "{err}"
    );
}
