//! Scene loading: punctual lights against closed-form irradiance, textures
//! with their encodings and transforms, binary glTF.

use crate::bsdf::Bsdf;
use crate::integrators::pt::{PtSettings, pixel_sample};
use crate::scene::Scene;
use glam::{Vec2, Vec3};
use serde_json::{Value, json};
use sppm_proto::pb::SceneBundle;
use sppm_tests::gltf::{Mesh, add_punctual_light, document, facing_quad, lambert, to_glb};

fn load(name: &str, main: Vec<u8>) -> Scene {
    Scene::from_bundle(&SceneBundle {
        main_name: name.into(),
        main: main.into(),
        files: vec![],
    })
    .unwrap()
}

fn json_scene(doc: &Value) -> Scene {
    load("test.gltf", serde_json::to_vec(doc).unwrap())
}

/// A grey (albedo 0.5) wall at z = -2 facing a narrow camera at the origin,
/// lit only by `light` on a node at (0, 0, -1) with `rotation`.
fn lit_wall(light: Value, rotation: [f32; 4]) -> Value {
    let mut doc = document(
        &[Mesh {
            triangles: facing_quad(-2.0, 10.0),
            material: lambert([0.5; 3], [0.0; 3]),
        }],
        Some(([0.0, 0.0, 0.0], 0.05)),
    );
    add_punctual_light(&mut doc, light, [0.0, 0.0, -1.0], rotation);
    doc
}

/// The centre pixel's radiance (mean of 16 jittered paths).
fn centre(scene: &Scene) -> Vec3 {
    let s = PtSettings {
        width: 5,
        height: 5,
        spp: 16,
        seed: 2,
        max_depth: 0,
        lens: Default::default(),
    };
    (0..s.spp)
        .map(|k| pixel_sample(scene, &s, 2, 2, k))
        .sum::<Vec3>()
        / s.spp as f32
}

/// L = albedo / pi * E with E = I cos / d^2 (point, spot inside its inner
/// cone) or E = colour * intensity (directional); seen from the light the
/// pixel spans 10 mrad, over which cos / d^2 changes by under 2e-4.
#[test]
fn punctual_lights_give_the_closed_form_radiance() {
    let identity = [0.0, 0.0, 0.0, 1.0];
    let expect = |e: f32| 0.5 / std::f32::consts::PI * e;
    let cases = [
        (
            "point",
            json!({"type": "point", "color": [1.0, 0.5, 0.25], "intensity": 10.0}),
            identity,
            Vec3::new(10.0, 5.0, 2.5),
        ),
        (
            "spot",
            json!({"type": "spot", "intensity": 8.0, "spot": {"innerConeAngle": 0.1, "outerConeAngle": 0.3}}),
            identity,
            Vec3::splat(8.0),
        ),
        // Turned half a turn about +Y, the spot shines away from the wall.
        (
            "spot turned away",
            json!({"type": "spot", "intensity": 8.0, "spot": {"innerConeAngle": 0.1, "outerConeAngle": 0.3}}),
            [0.0, 1.0, 0.0, 0.0],
            Vec3::ZERO,
        ),
        (
            "directional",
            json!({"type": "directional", "intensity": 3.0}),
            identity,
            Vec3::splat(3.0),
        ),
    ];
    for (name, light, rotation, e) in cases {
        let scene = json_scene(&lit_wall(light, rotation));
        assert_eq!(scene.lights.punctual.len(), 1);
        let l = centre(&scene);
        let want = Vec3::new(expect(e.x), expect(e.y), expect(e.z));
        assert!(
            (l - want).abs().max_element() <= 1e-3 * want.max_element().max(1e-3),
            "{name}: {l} vs {want}"
        );
    }
}

/// Between the cones, the spot's falloff as KHR_lights_punctual gives it,
/// t = clamp((cos - cos_outer) / (cos_inner - cos_outer)) and t^2, the
/// spot turned by `b` off the line to the lit point, in all three channels.
/// The camera is 250 x narrower than `lit_wall`'s: seen from the light the
/// pixel spans 40 microradians, across which the falloff changes by under
/// 0.5% (at 0.28 rad, where it is steepest against its value), so the mean
/// of 16 jittered samples is within 1e-3 of the falloff at the centre.
#[test]
fn a_spot_falls_off_between_its_cones_as_gltf_says() {
    let (inner, outer) = (0.1f32, 0.3f32);
    for b in [0.12f32, 0.2, 0.28] {
        let mut doc = document(
            &[Mesh {
                triangles: facing_quad(-2.0, 10.0),
                material: lambert([0.5; 3], [0.0; 3]),
            }],
            Some(([0.0, 0.0, 0.0], 0.0002)),
        );
        let light = json!({"type": "spot", "color": [1.0, 0.5, 0.25], "intensity": 8.0,
                           "spot": {"innerConeAngle": inner, "outerConeAngle": outer}});
        add_punctual_light(
            &mut doc,
            light,
            [0.0, 0.0, -1.0],
            [0.0, (b / 2.0).sin(), 0.0, (b / 2.0).cos()],
        );
        let t = ((b.cos() - outer.cos()) / (inner.cos() - outer.cos())).clamp(0.0, 1.0);
        let want = Vec3::new(1.0, 0.5, 0.25) * (8.0 * t * t * 0.5 / std::f32::consts::PI);
        let l = centre(&json_scene(&doc));
        assert!(
            (l - want).abs().max_element() <= 1e-3 * want.max_element(),
            "turned {b}: {l} vs {want}"
        );
    }
}

/// A 2 x 2 RGBA PNG as a data URI.
fn png_uri(texels: [[u8; 4]; 4]) -> String {
    sppm_tests::gltf::png_data_uri(2, 2, &texels)
}

#[test]
fn textures_are_decoded_transformed_and_classified_on_factors() {
    let mut doc = document(
        &[Mesh {
            triangles: facing_quad(-2.0, 1.0),
            material: json!({}),
        }],
        Some(([0.0, 0.0, 0.0], 0.8)),
    );
    // Texels: (0,0) mid grey, (1,0) red, (0,1) green, (1,1) blue.
    doc["images"] = json!([
        {"uri": png_uri([[128, 128, 128, 255], [255, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255]])},
        {"uri": png_uri([[0, 64, 255, 255], [0, 255, 0, 255], [0, 0, 0, 255], [0, 0, 0, 255]])}
    ]);
    doc["samplers"] = json!([{"magFilter": 9728, "wrapS": 33071, "wrapT": 33071}]);
    doc["textures"] = json!([{"source": 0, "sampler": 0}, {"source": 1, "sampler": 0}]);
    doc["extensionsUsed"] = json!(["KHR_texture_transform", "KHR_materials_emissive_strength"]);
    doc["materials"] = json!([{
        "pbrMetallicRoughness": {
            "baseColorFactor": [1.0, 0.5, 1.0, 1.0],
            "baseColorTexture": {"index": 0, "extensions": {"KHR_texture_transform": {"offset": [0.5, 0.0]}}},
            "metallicFactor": 0.5, "roughnessFactor": 1.0,
            "metallicRoughnessTexture": {"index": 1}
        },
        "emissiveFactor": [1.0, 1.0, 1.0],
        "emissiveTexture": {"index": 0},
        "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 2.0}}
    }]);
    // UVs for the quad's six vertices (the texture is sampled per point).
    let scene = json_scene(&doc);
    let m = &scene.materials[0];
    assert!(m.is_textured());
    let decode = |c: u8| crate::scene::texture::srgb_to_linear(c as f32 / 255.0);
    // uv (0.25, 0.25) + offset (0.5, 0) lands on texel (1, 0): red, times the factor.
    match m.bsdf(&scene.textures, Vec2::new(0.25, 0.25)) {
        Bsdf::Pbr(p) => {
            assert!(
                (p.base - Vec3::new(1.0, 0.0, 0.0)).length() < 1e-6,
                "{}",
                p.base
            );
            // Metallic-roughness texel (0, 0) is linear: B = 1, G = 64/255.
            assert!((p.metallic - 0.5).abs() < 1e-6);
            let r = 64.0f32 / 255.0;
            assert!((p.alpha - r * r).abs() < 1e-5, "alpha {}", p.alpha);
        }
        b => panic!("expected the glTF BRDF, got {b:?}"),
    }
    // The emissive texture has no transform: texel (0, 0), sRGB-decoded, x strength 2.
    let le = m.emitted(&scene.textures, Vec2::new(0.25, 0.25), true);
    assert!(
        (le - Vec3::splat(2.0 * decode(128))).length() < 1e-5,
        "{le}"
    );
    // Without TEXCOORD_0 the loader says so.
    assert!(
        scene.warnings.iter().any(|w| w.contains("TEXCOORD_0")),
        "{:?}",
        scene.warnings
    );
}

/// A .glb with its BIN chunk renders the same bits as the .gltf.
#[test]
fn binary_gltf_renders_like_its_json_twin() {
    let doc = sppm_tests::gltf::furnace(0.5, 1.0);
    let a = json_scene(&doc);
    let b = load("test.glb", to_glb(&doc));
    assert_eq!(a.tris, b.tris);
    let s = PtSettings {
        width: 4,
        height: 4,
        spp: 4,
        seed: 9,
        max_depth: 0,
        lens: Default::default(),
    };
    for k in 0..s.spp {
        assert_eq!(pixel_sample(&a, &s, 1, 2, k), pixel_sample(&b, &s, 1, 2, k));
    }
}

/// Every scene the project ships loads, with its README, its light and the
/// triangles its README describes.
#[test]
fn the_shipped_scenes_load_as_their_readmes_say() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes");
    // The caustic scenes: the room's 16 triangles, 2 each for the light,
    // the ceiling hole's cover and the mirror, and a sphere of 1,280 faces
    // (caustic) or 320 facets (sharp-caustic).
    for (name, tris) in [
        ("cornell-box", 2578),
        ("caustic", 16 + 6 + 1280),
        ("sharp-caustic", 16 + 6 + 320),
    ] {
        let dir = root.join(name);
        assert!(dir.join("README.md").is_file(), "{name} has no README");
        let scene = Scene::open(&dir.join("scene.gltf")).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(scene.tris.len(), tris, "{name}");
        assert!(scene.lights.power() > 0.0, "{name} has no light");
    }
}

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
    assert!(!b.tri_ns.is_empty() && !b.tri_uv.is_empty());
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
