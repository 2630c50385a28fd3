//! The points' wire form: what the photon pass reads kept bit for bit on
//! a real camera pass (glossy and Lambertian points, footprints), and
//! every malformed input refused by name.

use super::*;
use crate::integrators::sppm::{
    IterationPoints, IterationSettings, Partial, camera_pass, camera_pass_rows, trace_batch,
};
use crate::scene::Scene;

fn scene(name: &str) -> Scene {
    let p = format!("{}/../scenes/{name}", env!("CARGO_MANIFEST_DIR"));
    Scene::open(std::path::Path::new(&p)).unwrap()
}

fn settings() -> IterationSettings {
    IterationSettings {
        width: 24,
        height: 16,
        seed: 5,
        ..Default::default()
    }
}

/// What the photon pass reads of every point, as its bits: the whole
/// point where its BSDF is evaluated, else its pixel, position, normal,
/// weight and footprint.
fn bits(points: &[VisiblePoint]) -> Vec<String> {
    points
        .iter()
        .map(|v| match v.diffuse_weight() {
            Some(w) => format!("{} {:?} {:?} {w:?} {}", v.pixel, v.p, v.n, v.footprint),
            None => format!("{v:?}"),
        })
        .collect()
}

/// A batch of photons' sums over `points`.
fn sums(scene: &Scene, s: &IterationSettings, points: Vec<VisiblePoint>) -> String {
    let n = (s.width * s.height) as usize;
    let pts = IterationPoints::new(std::sync::Arc::new(points), &vec![0.05; n]);
    let mut p = Partial::new(n, s.flux);
    p.add_all(&trace_batch(scene, &pts, s, (3, 0, 20_000)));
    format!("{:?}", p.take().unwrap().encode(3, &[(0, 20_000)]))
}

/// The decoded weight of a diffuse point is its own, bit for bit.
#[test]
fn pi_times_its_inverse_is_one_in_f32() {
    assert_eq!(std::f32::consts::PI * std::f32::consts::FRAC_1_PI, 1.0);
}

/// A pass divided in three shares and put together from their encodings
/// is the whole pass, point for point and bit for bit.
#[test]
fn shares_put_together_are_the_whole_pass() {
    for name in ["cornell-box/scene.gltf", "glossy-spheres/scene.gltf"] {
        let scene = scene(name);
        let s = settings();
        let (whole, _) = camera_pass(&scene, &s, 3, 3, 0..s.height);
        assert!(whole.len() > 200, "{name}: {}", whole.len());
        let shares = [0..5u32, 5..11, 11..16];
        let encoded: Vec<(u32, u32, Vec<u8>)> = shares
            .iter()
            .map(|r| {
                let (p, _) = camera_pass_rows(&scene, &s, (3, 3), r.clone(), r.clone());
                (r.start, r.end - r.start, encode(&p))
            })
            .collect();
        let (own, _) = camera_pass_rows(&scene, &s, (3, 3), 5..11, 5..11);
        let received: Vec<(u32, u32, &[u8])> =
            encoded.iter().map(|(f, n, b)| (*f, *n, &b[..])).collect();
        let all = assemble(own.clone(), 5..11, &received, (s.width, s.height, 1)).unwrap();
        assert_eq!(bits(&all), bits(&whole), "{name}");
        // The photons deposit the same sums in either.
        assert_eq!(
            sums(&scene, &s, all),
            sums(&scene, &s, whole.clone()),
            "{name}"
        );
        // Sent without the worker's own rows, the same.
        let others = [received[0], received[2]];
        let all = assemble(own, 5..11, &others, (s.width, s.height, 1)).unwrap();
        assert_eq!(bits(&all), bits(&whole), "{name}");
        let tags: std::collections::HashSet<_> = whole
            .iter()
            .map(|v| std::mem::discriminant(&v.bsdf))
            .collect();
        if name.starts_with("glossy") {
            assert!(tags.len() >= 2, "{name}: one kind of BSDF only");
            assert!(whole.iter().any(|v| v.diffuse_weight().is_none()), "{name}");
        }
    }
}

/// Rows missing, overlapping or past the image, bytes cut short, a point
/// out of its rows or out of order, a NaN, a bad tag: each refused, named.
#[test]
fn malformed_points_are_refused_by_name() {
    let scene = scene("cornell-box/scene.gltf");
    let s = settings();
    let size = (s.width, s.height, 1);
    let (a, _) = camera_pass_rows(&scene, &s, (0, 0), 0..8, 0..8);
    let (b, _) = camera_pass_rows(&scene, &s, (0, 0), 8..16, 8..16);
    let eb = encode(&b);
    let err =
        |r: Result<Vec<VisiblePoint>, PointsError>| r.map(|v| v.len()).unwrap_err().to_string();
    // Rows 8.. missing, rows overlapping, rows past the image.
    assert!(
        err(assemble(a.clone(), 0..8, &[], size)).contains("end at row 8, not at the image's 16")
    );
    let e = err(assemble(a.clone(), 0..8, &[(4, 12, &eb)], size));
    assert!(e.contains("rows [4, +12) overlap"), "{e}");
    let e = err(assemble(a.clone(), 0..8, &[(8, 9, &eb)], size));
    assert!(e.contains("rows [8, +9)"), "{e}");
    // Not zstd; cut short inside a point.
    let e = err(decode(8, 8, (s.width, 1), b"not zstd"));
    assert!(e.contains("not a zstd frame"), "{e}");
    let raw = zstd::bulk::decompress(&eb, 1 << 20).unwrap();
    let cut = zstd::bulk::compress(&raw[..raw.len() - 3], 1).unwrap();
    let e = err(decode(8, 8, (s.width, 1), &cut));
    assert!(e.contains("end inside point"), "{e}");
    // Points of the wrong rows, out of order, not finite, a bad tag.
    let e = err(decode(0, 8, (s.width, 1), &eb));
    assert!(e.contains("outside those rows"), "{e}");
    let mut swapped = b.clone();
    swapped.swap(0, 1);
    let e = err(decode(8, 8, (s.width, 1), &encode(&swapped)));
    assert!(e.contains("point 1 is of pixel"), "{e}");
    let mut nan = b.clone();
    nan[2].n.x = f32::NAN;
    let e = err(decode(8, 8, (s.width, 1), &encode(&nan)));
    assert!(e.contains("point 2 has a position"), "{e}");
    // Two points of one pixel: one more than one eye ray gives it; with
    // two eye rays they pass.
    let mut twice = b.clone();
    twice[1].pixel = twice[0].pixel;
    let e = err(decode(8, 8, (s.width, 1), &encode(&twice)));
    assert!(e.contains("point 1 is of pixel"), "{e}");
    assert_eq!(
        decode(8, 8, (s.width, 2), &encode(&twice)).unwrap().len(),
        b.len()
    );
    let mut tagged = raw.clone();
    tagged[0] = 9;
    let e = err(decode(
        8,
        8,
        (s.width, 1),
        &zstd::bulk::compress(&tagged, 1).unwrap(),
    ));
    assert!(e.contains("point 0 has BSDF tag 9"), "{e}");
    // And the good ones pass.
    assert_eq!(decode(8, 8, (s.width, 1), &eb).unwrap().len(), b.len());
}
