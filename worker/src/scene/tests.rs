//! Scene loading: punctual lights against closed-form irradiance, textures
//! with their encodings and transforms, binary glTF.

use crate::bsdf::Bsdf;
use crate::integrators::pt::{PtSettings, pixel_sample};
use crate::scene::Scene;
use glam::{Vec2, Vec3};
use serde_json::{Value, json};
use sppm_proto::pb::SceneBundle;
use sppm_tests::gltf::{Mesh, add_punctual_light, document, facing_quad, lambert, to_glb};

pub(super) fn load(name: &str, main: Vec<u8>) -> Scene {
    Scene::from_bundle(&SceneBundle {
        main_name: name.into(),
        main: main.into(),
        files: vec![],
    })
    .unwrap()
}

pub(super) fn json_scene(doc: &Value) -> Scene {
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
pub(super) fn centre(scene: &Scene) -> Vec3 {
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
pub(super) fn png_uri(texels: [[u8; 4]; 4]) -> String {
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
    assert_eq!(m.uv_sets(), [true, false]);
    let decode = |c: u8| crate::scene::texture::srgb_to_linear(c as f32 / 255.0);
    // uv (0.25, 0.25) + offset (0.5, 0) lands on texel (1, 0): red, times the factor.
    match m.bsdf(&scene.textures, [Vec2::new(0.25, 0.25); 2]) {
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
    let le = m.emitted(&scene.textures, [Vec2::new(0.25, 0.25); 2], true);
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
        // The sun's rooms: 8 for the walls without a window and the
        // ceiling, 2 for the floor, 8 around the window, 2 for the mirror.
        ("sun-window", 8 + 2 + 8 + 2),
        ("wide-window", 8 + 2 + 8 + 2),
    ] {
        let dir = root.join(name);
        assert!(dir.join("README.md").is_file(), "{name} has no README");
        let scene = Scene::open(&dir.join("scene.gltf")).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(scene.tris.len(), tris, "{name}");
        assert!(scene.lights.power() > 0.0, "{name} has no light");
    }
}
