//! The path tracer against analytic answers: the white furnace, the image
//! orientation of the conventions, and samples replayed out of order.

use super::*;
use crate::scene::Scene;
use glam::DVec3;
use sppm_proto::pb::SceneBundle;

pub(crate) fn scene_from_json(name: &str, doc: &serde_json::Value) -> Scene {
    let bundle = SceneBundle {
        main_name: name.into(),
        main: serde_json::to_vec(doc).unwrap().into(),
        files: vec![],
    };
    Scene::from_bundle(&bundle).unwrap()
}

/// Every pixel of a closed box with emission Le = 1 and albedo a on every
/// face sees Le / (1 - a). Each pixel's mean over 256 paths is compared
/// with the answer within 5 of its own measured standard errors, and the
/// image mean within 4 standard errors of the mean (both from the sample
/// variance, not a guessed tolerance).
#[test]
fn white_furnace() {
    for albedo in [0.8f32, 0.99] {
        let scene = scene_from_json("furnace.gltf", &sppm_tests::gltf::furnace(albedo, 1.0));
        let s = PtSettings {
            width: 16,
            height: 16,
            spp: 256,
            seed: 7,
            max_depth: 0,
            lens: Default::default(),
        };
        let expected = 1.0 / (1.0 - albedo as f64);
        let (mut all_sum, mut all_sq, mut n_all) = (0f64, 0f64, 0f64);
        for py in 0..s.height {
            for px in 0..s.width {
                let (mut sum, mut sq) = (DVec3::ZERO, DVec3::ZERO);
                for k in 0..s.spp {
                    let v = pixel_sample(&scene, &s, px, py, k).as_dvec3();
                    sum += v;
                    sq += v * v;
                }
                let n = s.spp as f64;
                let mean = sum / n;
                let var = (sq / n - mean * mean) * (n / (n - 1.0));
                for c in 0..3 {
                    let se = (var[c] / n).sqrt();
                    assert!(
                        (mean[c] - expected).abs() < 5.0 * se,
                        "albedo {albedo}: pixel ({px},{py}) channel {c}: {} vs {expected} (se {se})",
                        mean[c]
                    );
                }
                all_sum += sum.x;
                all_sq += sq.x;
                n_all += n;
            }
        }
        let mean = all_sum / n_all;
        let se = ((all_sq / n_all - mean * mean) / n_all).sqrt();
        assert!(
            (mean - expected).abs() < 4.0 * se,
            "albedo {albedo}: image mean {mean} vs {expected} (se {se})"
        );
        // The test can fail: 4 standard errors are a small share of the answer.
        assert!(
            4.0 * se < 0.02 * expected,
            "furnace too noisy to test: se {se}"
        );
    }
}

pub(crate) fn cornell() -> Scene {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/cornell-box/scene.gltf");
    Scene::open(&path).unwrap()
}

/// Primary rays with direct light: the red wall is on the left, the green
/// on the right, the light at the top, per the conventions' image axes.
#[test]
fn orientation_red_left_green_right_light_on_top() {
    let scene = cornell();
    let s = PtSettings {
        width: 32,
        height: 32,
        spp: 16,
        seed: 1,
        max_depth: 1,
        lens: Default::default(),
    };
    let (img, dropped) = render_tile(
        &scene,
        &s,
        Tile {
            x0: 0,
            y0: 0,
            x1: 32,
            y1: 32,
        },
    );
    assert_eq!(dropped, 0);
    let px = |x: usize, y: usize| Vec3::from_slice(&img[(y * 32 + x) * 3..]);
    let column = |x: usize| (8..24).map(|y| px(x, y)).sum::<Vec3>();
    let (left, right) = (column(2), column(29));
    assert!(left.x > 3.0 * left.y, "left wall should be red: {left}");
    assert!(
        right.y > 1.5 * right.x,
        "right wall should be green: {right}"
    );
    // The light (radiance 17, 12, 4) is seen in row 4 (the ceiling at z = 0
    // is 0.72 tan(yfov / 2) above the centre), centred.
    let top = px(16, 4);
    let bottom = px(16, 29);
    assert!(
        top.x > 10.0 && top.x > 5.0 * bottom.x,
        "light should be on top: top {top}, bottom {bottom}"
    );
}

/// A pixel's value depends only on (seed, pixel, sample): rendering the
/// image as four tiles in reverse order gives the same bits.
#[test]
fn tiles_in_any_order_give_the_same_bits() {
    let scene = cornell();
    let s = PtSettings {
        width: 16,
        height: 16,
        spp: 4,
        seed: 3,
        max_depth: 0,
        lens: Default::default(),
    };
    let (whole, _) = render_tile(
        &scene,
        &s,
        Tile {
            x0: 0,
            y0: 0,
            x1: 16,
            y1: 16,
        },
    );
    let mut assembled = vec![0f32; whole.len()];
    for (x0, y0) in [(8, 8), (0, 8), (8, 0), (0, 0)] {
        let t = Tile {
            x0,
            y0,
            x1: x0 + 8,
            y1: y0 + 8,
        };
        let (part, _) = render_tile(&scene, &s, t);
        for row in 0..8 {
            let dst = ((y0 + row) * 16 + x0) as usize * 3;
            assembled[dst..dst + 24]
                .copy_from_slice(&part[row as usize * 24..row as usize * 24 + 24]);
        }
    }
    assert!(
        whole
            .iter()
            .zip(&assembled)
            .all(|(a, b)| a.to_bits() == b.to_bits())
    );
}

/// The blind spot is named where a punctual light meets a mirror or smooth
/// glass (sun-window: the sun and a mirror on the floor; a point light
/// under a mirror), and nowhere else: not for cornell-box (an area light
/// and glass), nor for punctual lights among rough surfaces only.
#[test]
fn blind_spot_named_only_for_a_punctual_light_by_way_of_a_delta_surface() {
    let sun = Scene::open(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/sun-window/scene.gltf"),
    )
    .unwrap();
    let said = blind_spot(&sun).expect("sun-window's sun by way of its mirror");
    assert!(said.contains("(1 here)"), "{said}");
    let mirror = scene_from_json(
        "mirror.gltf",
        &sppm_tests::gltf::light_under_mirror(0.5, 1.0),
    );
    assert!(blind_spot(&mirror).is_some());
    assert_eq!(blind_spot(&cornell()), None);
    for (name, doc) in sppm_tests::gltf::punctual_corners() {
        let scene = scene_from_json("corner.gltf", &doc);
        assert!(!scene.lights.punctual.is_empty(), "{name}");
        assert_eq!(blind_spot(&scene), None, "{name}");
    }
}
