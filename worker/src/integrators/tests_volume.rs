//! Absorbing glass (`KHR_materials_volume`'s attenuation) against Beer's
//! law: a slab of index 1 (no Fresnel reflection, no bending) of
//! thickness d in front of an emitter shows it times exp(-sigma_a d), to
//! the camera paths of the path tracer and of SPPM, and to SPPM's photons
//! passing it on their way to a floor.

use super::pt::tests::scene_from_json;
use super::pt::{PtSettings, pixel_sample};
use super::sppm::tests::{mean_se, one_iteration};
use super::sppm::{IterationSettings, camera_pass};
use glam::Vec3;
use serde_json::{Value, json};
use sppm_tests::gltf::{Mesh, add_punctual_light, document, facing_quad, inward_box, lambert};

/// attenuationColor (0.5, 0.25, 1) at attenuationDistance 0.5: sigma_a =
/// (2 ln 2, 4 ln 2, 0) per metre, through 0.4 m: 0.5^0.8, 0.25^0.8, 1.
const THICKNESS: f32 = 0.4;
fn transmittance() -> Vec3 {
    Vec3::new(0.5f32.powf(0.8), 0.25f32.powf(0.8), 1.0)
}

/// The glass: a closed box (faces outwards) of index 1 that absorbs.
fn glass() -> Mesh {
    Mesh {
        triangles: inward_box(-1.0, 1.0)
            .iter()
            .map(|&[a, b, c]| [a, c, b])
            .collect(),
        material: json!({
            "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0], "metallicFactor": 0.0, "roughnessFactor": 0.0},
            "extensions": {
                "KHR_materials_transmission": {"transmissionFactor": 1.0},
                "KHR_materials_ior": {"ior": 1.0},
                "KHR_materials_volume": {"thicknessFactor": 1.0, "attenuationColor": [0.5, 0.25, 1.0], "attenuationDistance": 0.5}
            }
        }),
    }
}

fn with_glass_extensions(doc: &mut Value) {
    for e in [
        "KHR_materials_transmission",
        "KHR_materials_ior",
        "KHR_materials_volume",
    ] {
        doc["extensionsUsed"].as_array_mut().unwrap().push(json!(e));
    }
}

/// An emitter (Le 1, black) at z = -2 seen from the origin through a slab
/// z in [-1.4, -1.0], wider than the view, which is narrow (yfov 0.01) so
/// that every ray crosses the slab square to it (a ray at angle theta
/// goes d / cos theta through it).
fn emitter_behind_glass() -> Value {
    let mut doc = document(
        &[
            glass(),
            Mesh {
                triangles: facing_quad(-2.0, 10.0),
                material: lambert([0.0; 3], [1.0; 3]),
            },
        ],
        Some(([0.0, 0.0, 0.0], 0.01)),
    );
    with_glass_extensions(&mut doc);
    doc["nodes"][0]["scale"] = json!([5.0, 5.0, THICKNESS / 2.0]);
    doc["nodes"][0]["translation"] = json!([0.0, 0.0, -1.2]);
    doc
}

#[test]
fn the_camera_sees_an_emitter_through_glass_by_beers_law() {
    let scene = scene_from_json("glass.gltf", &emitter_behind_glass());
    assert!(scene.absorbing);
    let want = transmittance();
    let s = PtSettings {
        width: 8,
        height: 8,
        spp: 2,
        seed: 3,
        max_depth: 0,
        lens: Default::default(),
    };
    for i in 0..64 {
        for k in 0..s.spp {
            let l = pixel_sample(&scene, &s, i % 8, i / 8, k);
            assert!((l - want).abs().max_element() < 1e-4, "pt: {l} vs {want}");
        }
    }
    // SPPM's camera pass: the emitter seen along the glass is its Ld.
    let s = IterationSettings {
        width: 8,
        height: 8,
        seed: 3,
        ..Default::default()
    };
    let (_, ld) = camera_pass(&scene, &s, 0, 0, 0..s.height);
    for c in ld.chunks_exact(3) {
        let l = Vec3::new(c[0], c[1], c[2]);
        assert!((l - want).abs().max_element() < 1e-4, "sppm: {l} vs {want}");
    }
    // Without the attenuation the emitter is seen whole.
    let mut clear = emitter_behind_glass();
    clear["materials"][0]["extensions"]["KHR_materials_volume"]
        .as_object_mut()
        .unwrap()
        .remove("attenuationDistance");
    let scene = scene_from_json("glass.gltf", &clear);
    assert!(!scene.absorbing);
    let l = pixel_sample(
        &scene,
        &PtSettings {
            width: 8,
            height: 8,
            spp: 1,
            seed: 3,
            max_depth: 0,
            lens: Default::default(),
        },
        4,
        4,
        0,
    );
    assert!((l - Vec3::ONE).abs().max_element() < 1e-4, "{l}");
}

/// A grey floor (albedo 0.5, 1 m square) at y = 0 under a slab y in
/// [0.8, 1.2] of its size (a small scene, for photons dense enough) and a
/// distant light straight down of irradiance 2, seen from y = 0.5
/// (below the glass) looking down. The only light on the floor has passed
/// the glass (shadow rays stop at it), so all of it comes from SPPM's
/// photons: albedo / pi * E * T, by channel, within 4 standard errors over
/// pixels (one pass of 1,000,000 photons, radius 0.02 m).
#[test]
fn photons_through_glass_lose_what_beers_law_says() {
    let mut doc = document(
        &[
            glass(),
            Mesh {
                triangles: sppm_tests::gltf::quad(
                    [-0.5, 0.0, 0.5],
                    [0.5, 0.0, 0.5],
                    [0.5, 0.0, -0.5],
                    [-0.5, 0.0, -0.5],
                )
                .to_vec(),
                material: lambert([0.5; 3], [0.0; 3]),
            },
        ],
        Some(([0.0, 0.5, 0.0], 0.6)),
    );
    with_glass_extensions(&mut doc);
    doc["nodes"][0]["scale"] = json!([0.5, THICKNESS / 2.0, 0.5]);
    doc["nodes"][0]["translation"] = json!([0.0, 1.0, 0.0]);
    let q = std::f32::consts::FRAC_1_SQRT_2;
    // Camera and light turned to look (and shine) down -y.
    doc["nodes"][2]["rotation"] = json!([-q, 0.0, 0.0, q]);
    add_punctual_light(
        &mut doc,
        json!({"type": "directional", "intensity": 2.0}),
        [0.0, 5.0, 0.0],
        [-q, 0.0, 0.0, q],
    );
    let scene = scene_from_json("floor.gltf", &doc);
    let s = IterationSettings {
        width: 16,
        height: 16,
        seed: 8,
        ..Default::default()
    };
    let (ld, l) = one_iteration(&scene, &s, 0.02, 1_000_000);
    assert!(ld.iter().all(|&v| v == 0.0), "the glass blocks shadow rays");
    let want = transmittance() * 0.5 / std::f32::consts::PI * 2.0;
    for c in 0..3 {
        let (m, se) = mean_se(&l.iter().map(|v| v[c]).collect::<Vec<_>>());
        let w = want[c] as f64;
        eprintln!("channel {c}: {m} vs {w} (se {se})");
        assert!(
            (m - w).abs() < 4.0 * se,
            "channel {c}: {m} vs {w} (se {se})"
        );
        assert!(se < 0.02 * w, "too noisy: se {se}");
    }
}
