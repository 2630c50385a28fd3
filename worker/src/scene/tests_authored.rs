//! Scenes as exporters and tools write them: mirrored nodes, required
//! and optional extensions, alpha modes, absorbing glass, quantized
//! attributes (docs/scene-conventions.md, sections 1, 3 and 5).

use super::tests::{centre, json_scene, load, png_uri};
use crate::integrators::pt::{PtSettings, pixel_sample};
use crate::scene::Scene;
use glam::Vec3;
use serde_json::{Value, json};
use sppm_proto::pb::SceneBundle;
use sppm_tests::gltf::{Mesh, document, facing_quad, lambert};

/// An emissive one-sided quad (emitting from its front only) facing the
/// camera, as authored or under a mirroring node: glTF's rule for negative
/// determinants keeps its front, so both look the same.
#[test]
fn a_mirroring_node_keeps_the_front_the_author_meant() {
    let doc = |scale: [f32; 3]| {
        let mut doc = document(
            &[Mesh {
                triangles: facing_quad(-2.0, 1.0),
                material: lambert([0.5; 3], [3.0; 3]),
            }],
            Some(([0.0, 0.0, 0.0], 0.4)),
        );
        doc["nodes"][0]["scale"] = json!(scale);
        doc
    };
    let plain = centre(&json_scene(&doc([1.0, 1.0, 1.0])));
    assert!((plain - Vec3::splat(3.0)).length() < 1e-4, "{plain}");
    // x mirrored: the quad's own shape, its winding reversed in world space.
    assert_eq!(centre(&json_scene(&doc([-1.0, 1.0, 1.0]))), plain);
    // Two mirrors make a rotation: the winding stays.
    assert_eq!(centre(&json_scene(&doc([-1.0, -1.0, 1.0]))), plain);
}

/// A required extension the loader does not read is refused by its name;
/// an optional one is one warning naming it; a required one it reads loads.
#[test]
fn required_extensions_are_refused_by_name_and_optional_ones_warned() {
    let base = document(
        &[Mesh {
            triangles: facing_quad(-2.0, 1.0),
            material: lambert([0.5; 3], [1.0; 3]),
        }],
        Some(([0.0, 0.0, 0.0], 0.4)),
    );
    for ext in [
        "KHR_draco_mesh_compression",
        "KHR_texture_basisu",
        "EXT_meshopt_compression",
        "EXT_texture_webp",
        "KHR_materials_pbrSpecularGlossiness",
        "KHR_materials_unlit",
        "MSFT_texture_dds",
    ] {
        let mut doc = base.clone();
        doc["extensionsUsed"] = json!(["KHR_materials_specular", ext]);
        doc["extensionsRequired"] = json!([ext]);
        let err = Scene::from_bundle(&SceneBundle {
            main_name: "req.gltf".into(),
            main: serde_json::to_vec(&doc).unwrap().into(),
            files: vec![],
        })
        .err()
        .unwrap_or_else(|| panic!("{ext} required and loaded"))
        .to_string();
        assert!(
            err.starts_with("req.gltf: ")
                && err.contains(&format!("extensionsRequired[0]: {ext} is required"))
                && err.contains("not supported"),
            "{err}"
        );
        // Optional, it is warned about once, by name.
        doc.as_object_mut().unwrap().remove("extensionsRequired");
        let scene = json_scene(&doc);
        let named: Vec<_> = scene.warnings.iter().filter(|w| w.contains(ext)).collect();
        assert_eq!(named.len(), 1, "{ext}: {:?}", scene.warnings);
    }
    let mut doc = base;
    doc["extensionsUsed"] = json!(["KHR_materials_specular", "KHR_texture_transform"]);
    doc["extensionsRequired"] = json!(["KHR_materials_specular", "KHR_texture_transform"]);
    assert!(
        json_scene(&doc)
            .warnings
            .iter()
            .all(|w| !w.contains("extension"))
    );
}

/// alphaMode: a coverage that cannot cut is opaque, bad factors and
/// cutoffs are refused by material, an emitter's alpha is warned about.
#[test]
fn alpha_modes_are_read_and_bad_ones_refused() {
    use crate::scene::material::Alpha;
    let with = |material: Value| {
        document(
            &[Mesh {
                triangles: facing_quad(-2.0, 1.0),
                material,
            }],
            Some(([0.0, 0.0, 0.0], 0.4)),
        )
    };
    let m = |mode: &str, alpha: f32, extra: Value| {
        let mut m = json!({"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, alpha]}, "alphaMode": mode});
        for (k, v) in extra.as_object().unwrap() {
            m[k] = v.clone();
        }
        m
    };
    let alpha_of = |doc: &Value| {
        let s = json_scene(doc);
        (s.materials[0].alpha, s.cutouts, s.warnings.clone())
    };
    let (a, cut, _) = alpha_of(&with(m("MASK", 0.3, json!({}))));
    assert_eq!((a, cut), (Alpha::Mask { cutoff: 0.5 }, true));
    let (a, cut, _) = alpha_of(&with(m("MASK", 0.7, json!({"alphaCutoff": 0.6}))));
    assert_eq!(
        (a, cut),
        (Alpha::Opaque, false),
        "a constant above the cutoff"
    );
    assert_eq!(alpha_of(&with(m("BLEND", 0.4, json!({})))).0, Alpha::Blend);
    assert_eq!(alpha_of(&with(m("BLEND", 1.0, json!({})))).0, Alpha::Opaque);
    let (a, _, warnings) = alpha_of(&with(m(
        "BLEND",
        0.4,
        json!({"emissiveFactor": [1.0, 1.0, 1.0]}),
    )));
    assert_eq!(a, Alpha::Opaque);
    assert!(
        warnings
            .iter()
            .any(|w| w.contains("material 0: an emissive material's alpha")),
        "{warnings:?}"
    );
    for (bad, says) in [
        (
            m("BLEND", 1.5, json!({})),
            "material 0: baseColorFactor's alpha 1.5 is not in [0, 1]",
        ),
        (
            m("MASK", 0.2, json!({"alphaCutoff": -1.0})),
            "material 0: alphaCutoff -1 is not finite",
        ),
    ] {
        let err = Scene::from_bundle(&SceneBundle {
            main_name: "alpha.gltf".into(),
            main: serde_json::to_vec(&with(bad)).unwrap().into(),
            files: vec![],
        })
        .err()
        .expect("refused")
        .to_string();
        assert!(err.contains(says), "{err}");
    }
}

/// KHR_materials_volume's attenuation: read on a solid dielectric, warned
/// about on another material, refused out of range.
#[test]
fn attenuation_is_read_on_solid_glass_only() {
    let with = |transmission: f32, color: [f32; 3], distance: f32| {
        let mut doc = document(
            &[Mesh {
                triangles: facing_quad(-2.0, 1.0),
                material: json!({"extensions": {
                    "KHR_materials_transmission": {"transmissionFactor": transmission},
                    "KHR_materials_volume": {"thicknessFactor": 1.0, "attenuationColor": color, "attenuationDistance": distance}
                }}),
            }],
            Some(([0.0, 0.0, 0.0], 0.4)),
        );
        doc["extensionsUsed"] = json!(["KHR_materials_transmission", "KHR_materials_volume"]);
        serde_json::to_vec(&doc).unwrap()
    };
    let s = load("v.gltf", with(1.0, [0.5, 1.0, 1.0], 2.0));
    let a = s.materials[0].absorption;
    assert!(
        (a.x - 0.5f32.ln().abs() / 2.0).abs() < 1e-6 && a.y == 0.0 && a.z == 0.0,
        "{a}"
    );
    assert!(s.absorbing);
    let s = load("v.gltf", with(0.5, [0.5, 1.0, 1.0], 2.0));
    assert!(!s.absorbing);
    assert!(
        s.warnings
            .iter()
            .any(|w| w.contains("material 0: attenuation is ignored")),
        "{:?}",
        s.warnings
    );
    for (color, distance) in [([1.5, 1.0, 1.0], 1.0), ([0.5, 1.0, 1.0], -1.0)] {
        let err = Scene::from_bundle(&SceneBundle {
            main_name: "v.gltf".into(),
            main: with(1.0, color, distance).into(),
            files: vec![],
        })
        .err()
        .expect("refused")
        .to_string();
        assert!(
            err.contains("material 0: KHR_materials_volume's attenuationColor"),
            "{err}"
        );
    }
}

/// KHR_mesh_quantization as gltfpack writes it: positions as unnormalized
/// shorts scaled back by the node's matrix, normals as normalized bytes,
/// texture coordinates as normalized unsigned shorts. The textured wall
/// renders as its float twin does; without the extension declared, the
/// same file is refused naming the accessor.
#[test]
fn quantized_attributes_render_as_their_float_twins() {
    use sppm_tests::gltf::add_buffer;
    let textured = |doc: &mut Value| {
        doc["images"] = json!([{"uri": png_uri([[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255], [255, 255, 255, 255]])}]);
        doc["samplers"] = json!([{"magFilter": 9728}]);
        doc["textures"] = json!([{"source": 0, "sampler": 0}]);
        doc["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0});
        // What the camera sees is the emission: the texels by their UVs.
        doc["materials"][0]["emissiveTexture"] = json!({"index": 0});
    };
    let tris = facing_quad(-2.0, 1.0);
    let uv = |p: [f32; 3]| [(p[0] + 1.0) / 2.0, (1.0 - p[1]) / 2.0];
    let mut float = document(
        &[Mesh {
            triangles: tris.clone(),
            material: lambert([1.0; 3], [1.0; 3]),
        }],
        Some(([0.0, 0.0, 0.0], 0.6)),
    );
    textured(&mut float);
    let uvs: Vec<[[f32; 2]; 3]> = tris.iter().map(|t| t.map(uv)).collect();
    sppm_tests::gltf::add_uvs(&mut float, 0, &uvs);
    sppm_tests::gltf::add_normals(&mut float, 0, &[[[0.0, 0.0, 1.0]; 3]; 2]);

    // The same wall, quantized: each element padded to 4 bytes.
    let mut q = float.clone();
    let corners: Vec<[f32; 3]> = tris.iter().flatten().copied().collect();
    let mut bytes = Vec::new();
    for p in &corners {
        for c in p {
            bytes.extend_from_slice(&((c * 1000.0).round() as i16).to_le_bytes());
        }
        bytes.extend_from_slice(&[0, 0]);
    }
    let pos_at = bytes.len();
    for _ in &corners {
        bytes.extend_from_slice(&[0, 0, 127, 0]);
    }
    let normal_at = bytes.len();
    for p in &corners {
        for c in uv(*p) {
            bytes.extend_from_slice(&((c * 65535.0).round() as u16).to_le_bytes());
        }
    }
    let buffer = add_buffer(&mut q, &bytes);
    let views = q["bufferViews"].as_array().unwrap().len();
    for (offset, length, stride) in [
        (0, pos_at, 8),
        (pos_at, normal_at - pos_at, 4),
        (normal_at, bytes.len() - normal_at, 4),
    ] {
        q["bufferViews"].as_array_mut().unwrap().push(json!({"buffer": buffer, "byteOffset": offset, "byteLength": length, "byteStride": stride}));
    }
    let accessors = q["accessors"].as_array().unwrap().len();
    for (k, (ty, kind, normalized)) in [
        (5122, "VEC3", false),
        (5120, "VEC3", true),
        (5123, "VEC2", true),
    ]
    .into_iter()
    .enumerate()
    {
        let mut a = json!({"bufferView": views + k, "componentType": ty, "count": 6, "type": kind, "normalized": normalized});
        if k == 0 {
            a["min"] = json!([-1000, -1000, -2000]);
            a["max"] = json!([1000, 1000, -2000]);
        }
        q["accessors"].as_array_mut().unwrap().push(a);
    }
    q["meshes"][0]["primitives"][0]["attributes"] =
        json!({"POSITION": accessors, "NORMAL": accessors + 1, "TEXCOORD_0": accessors + 2});
    q["nodes"][0]["scale"] = json!([0.001, 0.001, 0.001]);
    q["extensionsUsed"]
        .as_array_mut()
        .unwrap()
        .push(json!("KHR_mesh_quantization"));
    q["extensionsRequired"] = json!(["KHR_mesh_quantization"]);

    let (a, b) = (json_scene(&float), json_scene(&q));
    assert!(!b.tri_ns.is_empty() && !b.tri_uv[0].is_empty());
    let s = PtSettings {
        width: 6,
        height: 6,
        spp: 2,
        seed: 9,
        max_depth: 0,
        lens: Default::default(),
    };
    let mut seen = Vec::new();
    for y in 0..6 {
        for x in 0..6 {
            for k in 0..s.spp {
                let (l, m) = (pixel_sample(&a, &s, x, y, k), pixel_sample(&b, &s, x, y, k));
                seen.push(l);
                assert!(
                    (l - m).abs().max_element() < 1e-4 * l.max_element().max(1.0),
                    "({x}, {y}): {l} vs {m}"
                );
            }
        }
    }
    assert!(
        seen.iter().any(|l| l.x > 0.9 && l.y < 0.1),
        "red seen: {seen:?}"
    );
    assert!(seen.iter().any(|l| l.z > 0.9 && l.x < 0.1), "blue seen");
    // Undeclared, integer positions are not glTF: refused by accessor.
    let mut plain = q.clone();
    plain.as_object_mut().unwrap().remove("extensionsRequired");
    plain["extensionsUsed"] = json!(["KHR_materials_specular"]);
    let err = Scene::from_bundle(&SceneBundle {
        main_name: "q.gltf".into(),
        main: serde_json::to_vec(&plain).unwrap().into(),
        files: vec![],
    })
    .err()
    .expect("refused")
    .to_string();
    assert!(
        err.contains(&format!("POSITION accessor {accessors}: Vec3 I16")),
        "{err}"
    );
}

/// TEXCOORD_1: a texture that names set 1 (directly, or through
/// KHR_texture_transform's texCoord) reads set 1. The wall's set 0 is
/// mirrored left to right and its set 1 is the true one, so the wall looks
/// as its twin with the true set 0 only when set 1 is the one read.
#[test]
fn a_texture_reads_the_coordinate_set_it_names() {
    let tris = facing_quad(-2.0, 1.0);
    let uv = |p: [f32; 3]| [(p[0] + 1.0) / 2.0, (1.0 - p[1]) / 2.0];
    let mirrored = |p: [f32; 3]| [(1.0 - p[0]) / 2.0, (1.0 - p[1]) / 2.0];
    let wall = |set0: &dyn Fn([f32; 3]) -> [f32; 2],
                set1: Option<&dyn Fn([f32; 3]) -> [f32; 2]>| {
        let mut doc = document(
            &[Mesh {
                triangles: tris.clone(),
                material: lambert([1.0; 3], [1.0; 3]),
            }],
            Some(([0.0, 0.0, 0.0], 0.6)),
        );
        doc["images"] = json!([{"uri": png_uri([[255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255], [255, 255, 255, 255]])}]);
        doc["samplers"] = json!([{"magFilter": 9728}]);
        doc["textures"] = json!([{"source": 0, "sampler": 0}]);
        let uvs: Vec<[[f32; 2]; 3]> = tris.iter().map(|t| t.map(set0)).collect();
        sppm_tests::gltf::add_uvs(&mut doc, 0, &uvs);
        if let Some(set1) = set1 {
            let uvs: Vec<f32> = tris.iter().flatten().flat_map(|&p| set1(p)).collect();
            sppm_tests::gltf::add_attribute(&mut doc, 0, "TEXCOORD_1", "VEC2", &uvs, 6);
        }
        doc
    };
    let mut truth = wall(&uv, None);
    truth["materials"][0]["emissiveTexture"] = json!({"index": 0});
    let mut direct = wall(&mirrored, Some(&uv));
    direct["materials"][0]["emissiveTexture"] = json!({"index": 0, "texCoord": 1});
    let mut transformed = wall(&mirrored, Some(&uv));
    transformed["extensionsUsed"] = json!(["KHR_texture_transform"]);
    transformed["materials"][0]["emissiveTexture"] =
        json!({"index": 0, "extensions": {"KHR_texture_transform": {"texCoord": 1}}});
    let mut set0 = wall(&mirrored, Some(&uv));
    set0["materials"][0]["emissiveTexture"] = json!({"index": 0});
    // Base colour from set 0, emission from set 1: both sets are kept.
    let mut both = direct.clone();
    both["materials"][0]["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0});

    let s = PtSettings {
        width: 6,
        height: 6,
        spp: 1,
        seed: 9,
        max_depth: 0,
        lens: Default::default(),
    };
    let image = |doc: &Value| {
        let scene = json_scene(doc);
        let mut px = Vec::new();
        for y in 0..6 {
            for x in 0..6 {
                px.push(pixel_sample(&scene, &s, x, y, 0));
            }
        }
        (scene, px)
    };
    let (_, want) = image(&truth);
    assert!(want.iter().any(|l| l.x > 0.9 && l.y < 0.1), "red seen");
    assert!(want.iter().any(|l| l.y > 0.9 && l.x < 0.1), "green seen");
    for (name, doc) in [
        ("texCoord 1", &direct),
        ("transform's texCoord 1", &transformed),
        ("two sets", &both),
    ] {
        let (scene, got) = image(doc);
        assert!(!scene.tri_uv[1].is_empty(), "{name}: set 1 stored");
        for (k, (l, m)) in want.iter().zip(&got).enumerate() {
            assert!(
                (*l - *m).abs().max_element() < 1e-5,
                "{name}, pixel {k}: {l} vs {m}"
            );
        }
    }
    let (scene, _) = image(&both);
    assert_eq!(scene.materials[0].uv_sets(), [true, true]);
    // The mirrored set 0 read instead swaps the wall's halves.
    let (scene, got) = image(&set0);
    assert!(
        scene.tri_uv[1].is_empty(),
        "set 1 is not stored when no texture reads it"
    );
    assert!(
        want.iter()
            .zip(&got)
            .any(|(l, m)| (*l - *m).abs().max_element() > 0.5)
    );
}
