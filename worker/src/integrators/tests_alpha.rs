//! Alpha cutouts (MASK and BLEND) against closed forms: a card cut in half
//! lets a distant light through on one side only, for the path tracer's
//! shadow rays and for SPPM's photons, and a BLEND card lets through one
//! minus its coverage.

use super::pt::tests::scene_from_json;
use super::pt::{PtSettings, pixel_sample};
use super::sppm::IterationSettings;
use super::sppm::tests::{mean_se, one_iteration};
use serde_json::{Value, json};
use sppm_tests::gltf::{
    Mesh, add_punctual_light, add_uvs, document, facing_quad, lambert, png_data_uri, quad,
};

const ALBEDO: f32 = 0.5;
const E: f32 = 2.0;

/// A black card `quad` (u along its first edge, so u < 1/2 on the side of
/// its first vertex) of alphaMode `mode` with `factor` as the base
/// colour's alpha: MASK cards are cut where u < 1/2 by a 2 x 1 texture of
/// alphas 0 and 255 (nearest), BLEND cards have no texture.
fn add_card(doc: &mut Value, card: [[[f32; 3]; 3]; 2], mode: &str, factor: f32) {
    let mesh = doc["meshes"].as_array().unwrap().len();
    let mut cards = document(
        &[Mesh {
            triangles: card.to_vec(),
            material: json!({}),
        }],
        None,
    );
    add_uvs(
        &mut cards,
        0,
        &[
            [[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]],
            [[0.0, 0.0], [1.0, 1.0], [0.0, 1.0]],
        ],
    );
    // The card's buffers, views and accessor indices moved past the doc's.
    let (b0, v0, a0) = (
        doc["buffers"].as_array().unwrap().len(),
        doc["bufferViews"].as_array().unwrap().len(),
        doc["accessors"].as_array().unwrap().len(),
    );
    for v in cards["bufferViews"].as_array().unwrap() {
        let mut v = v.clone();
        v["buffer"] = json!(v["buffer"].as_u64().unwrap() as usize + b0);
        doc["bufferViews"].as_array_mut().unwrap().push(v);
    }
    for a in cards["accessors"].as_array().unwrap() {
        let mut a = a.clone();
        a["bufferView"] = json!(a["bufferView"].as_u64().unwrap() as usize + v0);
        doc["accessors"].as_array_mut().unwrap().push(a);
    }
    for b in cards["buffers"].as_array().unwrap() {
        doc["buffers"].as_array_mut().unwrap().push(b.clone());
    }
    let attributes = &cards["meshes"][0]["primitives"][0]["attributes"];
    let material = doc["materials"].as_array().unwrap().len();
    doc["meshes"]
        .as_array_mut()
        .unwrap()
        .push(json!({"primitives": [{"attributes": {
        "POSITION": attributes["POSITION"].as_u64().unwrap() as usize + a0,
        "TEXCOORD_0": attributes["TEXCOORD_0"].as_u64().unwrap() as usize + a0,
    }, "material": material}]}));
    let mut m = json!({
        "pbrMetallicRoughness": {"baseColorFactor": [0.0, 0.0, 0.0, factor], "metallicFactor": 0.0},
        "alphaMode": mode,
        "extensions": {"KHR_materials_specular": {"specularFactor": 0.0}}
    });
    if mode == "MASK" {
        doc["images"] = json!([{"uri": png_data_uri(2, 1, &[[0, 0, 0, 0], [0, 0, 0, 255]])}]);
        doc["samplers"] = json!([{"magFilter": 9728, "wrapS": 33071, "wrapT": 33071}]);
        doc["textures"] = json!([{"source": 0, "sampler": 0}]);
        m["pbrMetallicRoughness"]["baseColorTexture"] = json!({"index": 0});
    }
    doc["materials"].as_array_mut().unwrap().push(m);
    let node = doc["nodes"].as_array().unwrap().len();
    doc["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!({"mesh": mesh}));
    doc["scenes"][0]["nodes"]
        .as_array_mut()
        .unwrap()
        .push(json!(node));
}

/// A grey wall at z = -2 seen from the origin, lit by a distant light
/// along -z through a card at z = 1 behind the camera (so the camera sees
/// only the wall), cut where x < 0.
fn wall_behind_card(mode: &str, factor: f32) -> Value {
    let mut doc = document(
        &[Mesh {
            triangles: facing_quad(-2.0, 3.0),
            material: lambert([ALBEDO; 3], [0.0; 3]),
        }],
        Some(([0.0, 0.0, 0.0], 0.6)),
    );
    add_punctual_light(
        &mut doc,
        json!({"type": "directional", "intensity": E}),
        [0.0, 0.0, 5.0],
        [0.0, 0.0, 0.0, 1.0],
    );
    let h = 3.0;
    add_card(
        &mut doc,
        quad([-h, -h, 1.0], [h, -h, 1.0], [h, h, 1.0], [-h, h, 1.0]),
        mode,
        factor,
    );
    doc
}

/// The path tracer's radiance at the pixels of columns `cols` of a 16 x 8
/// image, `spp` paths each, one value a path.
fn pt_samples(scene: &crate::scene::Scene, cols: std::ops::Range<u32>, spp: u32) -> Vec<f64> {
    let s = PtSettings {
        width: 16,
        height: 8,
        spp,
        seed: 5,
        max_depth: 0,
        lens: Default::default(),
    };
    let mut v = Vec::new();
    for y in 0..s.height {
        for x in cols.clone() {
            for k in 0..spp {
                v.push(pixel_sample(scene, &s, x, y, k).x as f64);
            }
        }
    }
    v
}

/// MASK: the wall is albedo / pi * E exactly where the card is cut (x < 0,
/// the image's left) and black behind the card; nothing between.
#[test]
fn a_masked_card_casts_its_cut_out_shadow_for_the_path_tracer() {
    let scene = scene_from_json("card.gltf", &wall_behind_card("MASK", 1.0));
    assert!(scene.cutouts);
    let lit = ALBEDO as f64 / std::f64::consts::PI * E as f64;
    // Columns 0-5 and 10-15 are wholly on one side (the wall's x within
    // +-0.62 m; the cut at x = 0 falls between columns 7 and 8).
    for v in pt_samples(&scene, 0..6, 4) {
        assert!((v / lit - 1.0).abs() < 1e-4, "{v} vs {lit}");
    }
    for v in pt_samples(&scene, 10..16, 4) {
        assert_eq!(v, 0.0);
    }
    // Opaque (factor 1 and no cut) it shadows all.
    let mut opaque = wall_behind_card("MASK", 1.0);
    opaque["materials"][1]["alphaMode"] = json!("OPAQUE");
    let scene = scene_from_json("card.gltf", &opaque);
    assert!(!scene.cutouts);
    assert!(pt_samples(&scene, 0..16, 1).iter().all(|&v| v == 0.0));
}

/// BLEND of coverage 0.25: a shadow ray passes the card three times in
/// four, so the wall's mean is 0.75 albedo / pi * E (within 4 standard
/// errors; the samples are 0 or the lit value).
#[test]
fn a_blended_card_lets_through_one_minus_its_coverage() {
    let scene = scene_from_json("card.gltf", &wall_behind_card("BLEND", 0.25));
    let lit = ALBEDO as f64 / std::f64::consts::PI * E as f64;
    let v = pt_samples(&scene, 0..16, 64);
    let (m, se) = mean_se(&v);
    eprintln!("blend card: {} of lit (se {})", m / lit, se / lit);
    assert!((m - 0.75 * lit).abs() < 4.0 * se, "{m} vs {}", 0.75 * lit);
    assert!(se < 0.01 * lit);
    assert!(v.iter().all(|&x| x == 0.0 || (x / lit - 1.0).abs() < 1e-4));
}

/// A wall at z = -3 (x in [-3, 3], y in [0, 3]) that a distant light
/// straight down cannot reach (its cosine there is 0), a floor x in
/// [-2, 2], z in [-3, -1] below it, and above both at y = 3.5 a card of
/// the floor's shape, cut where x < 0 (MASK), or `None`: no card. The
/// camera at (0, 1.5, 2) sees only the wall, lit by the floor alone.
fn room_under_card(mode: Option<&str>) -> Value {
    let mut doc = document(
        &[
            Mesh {
                triangles: quad(
                    [-3.0, 0.0, -3.0],
                    [3.0, 0.0, -3.0],
                    [3.0, 3.0, -3.0],
                    [-3.0, 3.0, -3.0],
                )
                .to_vec(),
                material: lambert([0.8; 3], [0.0; 3]),
            },
            Mesh {
                triangles: quad(
                    [-2.0, 0.0, -1.0],
                    [2.0, 0.0, -1.0],
                    [2.0, 0.0, -3.0],
                    [-2.0, 0.0, -3.0],
                )
                .to_vec(),
                material: lambert([0.8; 3], [0.0; 3]),
            },
        ],
        Some(([0.0, 1.5, 2.0], 0.4)),
    );
    let s = std::f32::consts::FRAC_1_SQRT_2;
    add_punctual_light(
        &mut doc,
        json!({"type": "directional", "intensity": E}),
        [0.0, 10.0, -2.0],
        [-s, 0.0, 0.0, s],
    );
    if let Some(mode) = mode {
        let y = 3.5;
        add_card(
            &mut doc,
            quad(
                [-2.0, y, -1.0],
                [2.0, y, -1.0],
                [2.0, y, -3.0],
                [-2.0, y, -3.0],
            ),
            mode,
            1.0,
        );
    }
    doc
}

/// SPPM's photon radiance at each of a 16 x 16 image's pixels (one pass of
/// 3,200,000 photons at radius 0.05), and the path tracer's (256 paths).
fn photons_and_paths(doc: &Value) -> (Vec<f64>, Vec<f64>) {
    let scene = scene_from_json("room.gltf", doc);
    let s = IterationSettings {
        width: 16,
        height: 16,
        seed: 21,
        ..Default::default()
    };
    let (_, l) = one_iteration(&scene, &s, 0.05, 3_200_000);
    let sppm: Vec<f64> = l.iter().map(|c| c[0]).collect();
    let p = PtSettings {
        width: 16,
        height: 16,
        spp: 256,
        seed: 5,
        max_depth: 0,
        lens: Default::default(),
    };
    let pt = (0..256)
        .map(|i| {
            (0..p.spp)
                .map(|k| pixel_sample(&scene, &p, i % 16, i / 16, k).x as f64)
                .sum::<f64>()
                / p.spp as f64
        })
        .collect();
    (sppm, pt)
}

/// The mean of the left and of the right half of a 16 x 16 image.
fn halves(v: &[f64]) -> (f64, f64) {
    let side = |left: bool| {
        let s: Vec<f64> = (0..256)
            .filter(|i| (i % 16 < 8) == left)
            .map(|i| v[i])
            .collect();
        mean_se(&s).0
    };
    (side(true), side(false))
}

/// Photons pass a masked card where it is cut, as shadow rays do: the
/// wall, lit only by the floor, gets half the light it gets without the
/// card (the cut is the floor's mirror line, and so the image's), more on
/// the side of the lit half; SPPM's photons and the path tracer agree on
/// the whole wall (within 4 standard errors, over pixels) and on each half
/// within 10%, and an opaque card leaves the wall black for both. The
/// halves' SPPM / pt ratios measured at seeds 1-6: 0.974-1.017 (left),
/// 0.966-1.044 (right); at 400,000 photons the right's reached 0.87 and
/// 1.14.
#[test]
fn photons_pass_a_masked_card_where_it_is_cut() {
    let (s_cut, p_cut) = photons_and_paths(&room_under_card(Some("MASK")));
    let (s_none, p_none) = photons_and_paths(&room_under_card(None));
    let (ms, ses) = mean_se(&s_cut);
    let (mp, sep) = mean_se(&p_cut);
    let (ms0, _) = mean_se(&s_none);
    let (mp0, _) = mean_se(&p_none);
    let (sl, sr) = halves(&s_cut);
    let (pl, pr) = halves(&p_cut);
    eprintln!(
        "card: sppm {ms} (se {ses}) pt {mp} (se {sep}); no card: sppm {ms0} pt {mp0}; halves sppm {sl}/{sr} pt {pl}/{pr}"
    );
    assert!(
        (ms - mp).abs() < 4.0 * (ses * ses + sep * sep).sqrt(),
        "sppm {ms} pt {mp}"
    );
    assert!((ms / ms0 - 0.5).abs() < 0.05, "sppm {ms} of {ms0}");
    assert!((mp / mp0 - 0.5).abs() < 0.05, "pt {mp} of {mp0}");
    assert!(
        sl > 1.2 * sr && pl > 1.2 * pr,
        "sppm {sl}/{sr} pt {pl}/{pr}"
    );
    assert!((sl / pl - 1.0).abs() < 0.1 && (sr / pr - 1.0).abs() < 0.1);

    let mut opaque = room_under_card(Some("MASK"));
    opaque["materials"][2]["alphaMode"] = json!("OPAQUE");
    let (s_opaque, p_opaque) = photons_and_paths(&opaque);
    // (The path tracer's wall keeps about 1e-10: the light's direction,
    // from a quaternion in f32, grazes it at a cosine of about 1e-8.)
    assert!(s_opaque.iter().all(|&v| v == 0.0));
    assert!(p_opaque.iter().all(|&v| v < 1e-6 * mp0), "{p_opaque:?}");
}
