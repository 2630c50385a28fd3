//! The worker's SPPM passes against the white furnace, without the network:
//! one camera pass and one photon pass, their estimate formed here as the
//! coordinator would (L = Ld + Phi / (N_e pi R^2)).

use super::*;
use crate::integrators::pt::tests::scene_from_json;
use glam::DVec3;

/// Mean and standard error of the mean of `v` (the samples' own spread).
pub(crate) fn mean_se(v: &[f64]) -> (f64, f64) {
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
    (mean, (var / n).sqrt())
}

/// One SPPM iteration formed as the coordinator would: the camera pass's
/// Ld (RGB a pixel) and, at each visible point (in the camera pass's
/// order), the photon radiance Phi / (N_e pi R^2) by channel of
/// `photons` photons at a fixed `radius`. Asserts that every pixel has a
/// visible point, so the two are in pixel order.
pub(crate) fn one_iteration(
    scene: &crate::scene::Scene,
    s: &IterationSettings,
    radius: f32,
    photons: u32,
) -> (Vec<f32>, Vec<[f64; 3]>) {
    let (points, ld) = camera_pass(scene, s, 0, 0, 0..s.height);
    let n = points.len();
    assert_eq!(
        n,
        (s.width * s.height) as usize,
        "every pixel has a visible point"
    );
    let pts = IterationPoints::new(std::sync::Arc::new(points), &vec![radius; n]);
    let unit = s.flux;
    let mut partial = Partial::new(n, unit);
    partial.add_all(&trace_batch(scene, &pts, s, (0, 0, photons)));
    let d = partial.take().unwrap();
    let norm = 2f64.powi(unit.exponent)
        / (photons as f64 * std::f64::consts::PI * (radius as f64).powi(2));
    let mut l = vec![[0f64; 3]; n];
    for (k, &j) in d.regions.iter().enumerate() {
        l[j as usize] = d.phi[k].map(|v| v as f64 * norm);
    }
    (ld, l)
}

/// The photons `cuts` (photon indices, in order) of `iteration` traced as
/// batches in reverse order into three partials (three workers), and the
/// partials' sums added up over all `regions` regions.
pub(crate) fn traced_apart(
    (scene, pts, s): (&crate::scene::Scene, &IterationPoints, &IterationSettings),
    iteration: u64,
    cuts: &[u64],
    regions: u32,
) -> RegionSums {
    let n = regions as usize;
    let mut parts: Vec<Partial> = (0..3).map(|_| Partial::new(n, s.flux)).collect();
    for (i, w) in cuts.windows(2).enumerate().rev() {
        let d = trace_batch(scene, pts, s, (iteration, w[0], (w[1] - w[0]) as u32));
        parts[i % 3].add_all(&d);
    }
    let mut sum = RegionSums {
        regions: (0..regions).collect(),
        phi: vec![[0; 3]; n],
        m: vec![0; n],
        bias: vec![[0; 3]; n],
    };
    for p in &mut parts {
        let t = p.take().unwrap();
        for (k, &j) in t.regions.iter().enumerate() {
            let j = j as usize;
            sum.m[j] += t.m[k];
            for c in 0..3 {
                sum.phi[j][c] += t.phi[k][c];
                sum.bias[j][c] += t.bias[k][c];
            }
        }
    }
    sum
}

/// A closed box whose every face emits Le = 1 and reflects with albedo a:
/// radiance is Le / (1 - a) everywhere. The camera pass's direct light at
/// a visible point is emission plus one bounce of it, Le (1 + a); the
/// photon pass (deposits after the first bounce) carries the rest,
/// a^2 Le / (1 - a). The camera looks at the middle of the back face, so
/// no visible point's disk reaches an edge, and the radius (0.04 m) is
/// below half the 0.085 m pixel spacing there, so the pixels' estimates
/// are independent and their spread measures the noise of their mean.
#[test]
fn furnace_photon_pass() {
    let albedo = 0.8f64;
    let scene = scene_from_json(
        "furnace.gltf",
        &sppm_tests::gltf::furnace(albedo as f32, 1.0),
    );
    let cases = [
        (Kernel::Disk, Sequence::Independent),
        (Kernel::Smooth, Sequence::Independent),
        (Kernel::Smooth, Sequence::Sobol),
    ];
    for (kernel, sampler) in cases {
        let s = IterationSettings {
            width: 16,
            height: 16,
            seed: 11,
            kernel,
            photon_sampler: sampler,
            ..Default::default()
        };
        let (points, ld) = camera_pass(&scene, &s, 0, 0, 0..s.height);
        assert_eq!(points.len(), 256, "every pixel sees a diffuse wall");
        let radius = 0.04f32;
        let pts = IterationPoints::new(std::sync::Arc::new(points), &[radius; 256]);
        let photons = 1_000_000u32;
        let unit = s.flux;
        let mut partial = Partial::new(256, unit);
        partial.add_all(&trace_batch(&scene, &pts, &s, (0, 0, photons)));
        let d = partial.take().unwrap();

        // Direct light: emission and next-event estimation.
        let ld: Vec<f64> = ld.chunks_exact(3).map(|c| c[0] as f64).collect();
        let (m, se) = mean_se(&ld);
        let want = 1.0 + albedo;
        assert!(
            (m - want).abs() < 4.0 * se,
            "{kernel:?}: Ld {m} vs {want} (se {se})"
        );

        // Photons: flux over N_e pi R^2, every pixel (zero where none fell).
        let mut phi = vec![DVec3::ZERO; 256];
        for (k, &j) in d.regions.iter().enumerate() {
            phi[j as usize] = DVec3::from(d.phi[k].map(|v| v as f64 * 2f64.powi(unit.exponent)));
        }
        let area = std::f64::consts::PI * (radius as f64).powi(2);
        let l: Vec<f64> = phi.iter().map(|p| p.x / (photons as f64 * area)).collect();
        let (m, se) = mean_se(&l);
        let want = albedo * albedo / (1.0 - albedo);
        assert!(
            (m - want).abs() < 4.0 * se,
            "{kernel:?}, {sampler:?}: photon radiance {m} vs {want} (se {se})"
        );
        // The test can fail: 4 standard errors are a small share of the answer.
        assert!(
            4.0 * se < 0.03 * want,
            "{kernel:?}: too noisy to test: se {se}"
        );
        // Grey in, grey out.
        for p in &phi {
            assert!((p.x - p.y).abs() <= 1e-4 * p.x && (p.x - p.z).abs() <= 1e-4 * p.x);
        }
        // The sums are what the wire carries: sorted regions, counts > 0.
        assert!(d.regions.windows(2).all(|w| w[0] < w[1]));
        assert!(d.m.iter().all(|&m| m > 0));
    }
}

/// `max_photon_depth` D ends a photon at its D-th surface, and nothing
/// else: in the furnace of [`furnace_photon_pass`] a photon's k-th surface
/// (k >= 2, the first being direct light's) gives a^k Le, so the photon
/// radiance is the series' terms a^2 .. a^D (none for D = 1), whatever the
/// camera's `max_depth`; and the camera's `max_depth` alone (D = 0) leaves
/// the photons' whole a^2 / (1 - a).
#[test]
fn the_photon_depth_truncates_the_furnace_series() {
    let a = 0.8f64;
    let scene = scene_from_json("furnace.gltf", &sppm_tests::gltf::furnace(a as f32, 1.0));
    for (max_depth, max_photon_depth) in [(0, 1), (0, 2), (0, 4), (3, 0)] {
        let s = IterationSettings {
            width: 16,
            height: 16,
            seed: 13,
            max_depth,
            max_photon_depth,
            ..Default::default()
        };
        let photons = 400_000;
        let (_, l) = one_iteration(&scene, &s, 0.04, photons);
        let l: Vec<f64> = l.iter().map(|c| c[0]).collect();
        let (m, se) = mean_se(&l);
        let want: f64 = match max_photon_depth {
            0 => a * a / (1.0 - a),
            d => (2..=d).map(|k| a.powi(k as i32)).sum(),
        };
        if want == 0.0 {
            assert_eq!(m, 0.0, "D = 1: no photon is deposited");
            continue;
        }
        assert!(
            (m - want).abs() < 4.0 * se,
            "max_depth {max_depth}, max_photon_depth {max_photon_depth}: {m} vs {want} (se {se})"
        );
        // One more term (or one fewer) is far outside the bound.
        let next = a.powi(max_photon_depth.max(2) as i32 + 1);
        assert!(
            4.0 * se < 0.5 * next,
            "too noisy to tell D from D + 1: se {se}"
        );
    }
}

/// The photon pass's sums are exact integers: the photons of an iteration
/// traced as one batch, or as uneven batches out of order into three
/// partials summed afterwards (three workers), give the same bits.
#[test]
fn any_split_of_the_photons_gives_the_same_sums() {
    let scene = scene_from_json("furnace.gltf", &sppm_tests::gltf::furnace(0.7, 1.0));
    let s = IterationSettings {
        width: 8,
        height: 8,
        seed: 5,
        flux: FluxUnit { exponent: -36 },
        ..Default::default()
    };
    let (points, _) = camera_pass(&scene, &s, 3, 3, 0..s.height);
    let pts = IterationPoints::new(std::sync::Arc::new(points), &[0.3; 64]);
    let unit = s.flux;
    let mut whole = Partial::new(64, unit);
    let d = trace_batch(&scene, &pts, &s, (3, 0, 20_000));
    assert!(
        d.dense.is_empty(),
        "a small batch keeps its deposits as lists"
    );
    whole.add_all(&d);
    let whole = whole.take().unwrap();
    assert_eq!(whole.regions.len(), 64);

    // Kept as lists up to a bound, then as dense sums: the same sums.
    for limit in [0, 5_000] {
        let d = super::photon::trace_batch_keeping(&scene, &pts, &s, (3, 0, 20_000), limit);
        assert!(!d.dense.is_empty());
        let kept: usize = d.chunks.iter().map(|c| c.len()).sum();
        assert!(kept <= limit, "{kept} deposits kept over {limit}");
        let mut p = Partial::new(64, unit);
        p.add_all(&d);
        assert_eq!(p.take().unwrap(), whole, "keeping {limit}");
    }

    let cuts = [0u64, 7_001, 7_300, 12_345, 12_346, 20_000];
    assert_eq!(traced_apart((&scene, &pts, &s), 3, &cuts, 64), whole);
}

/// PPM's camera pass (camera iteration 0 at iteration 5): the visible
/// points of iteration 0, and the direct light of a new eye ray, the one
/// SPPM's pass of iteration 5 traces, to the bit.
#[test]
fn ppm_keeps_its_points_and_traces_its_direct_light_anew() {
    let scene = scene_from_json("furnace.gltf", &sppm_tests::gltf::furnace(0.5, 1.0));
    let s = IterationSettings {
        width: 8,
        height: 6,
        seed: 9,
        ..Default::default()
    };
    let key = |v: &[VisiblePoint]| -> Vec<[u32; 7]> {
        v.iter()
            .map(|p| {
                let [a, b, c] = p.p.to_array().map(f32::to_bits);
                let [d, e, f] = p.beta.to_array().map(f32::to_bits);
                [a, b, c, d, e, f, p.pixel]
            })
            .collect()
    };
    let (kept, ld0) = camera_pass(&scene, &s, 0, 0, 0..s.height);
    let (new, ld5) = camera_pass(&scene, &s, 5, 5, 0..s.height);
    let (ppm, ld) = camera_pass(&scene, &s, 0, 5, 2..4);
    assert_eq!(key(&ppm), key(&kept));
    assert_ne!(key(&new), key(&kept), "another iteration's eye rays");
    let rows = |l: &[f32]| l[2 * 8 * 3..4 * 8 * 3].to_vec();
    assert_eq!(ld, rows(&ld5), "Ld along iteration 5's eye rays");
    assert_ne!(ld, rows(&ld0));
}

/// The furnace's camera sees the back face square-on at 1 m, so every
/// pixel's footprint there is a square of side 2 tan(yfov / 2) / 16 (the
/// pinhole maps the image plane onto that face linearly), and its radius
/// that of the disk as large: side / sqrt(pi). `choose_radii` gives the
/// regions without a radius `scale` footprints, at most `max`, leaves the
/// others alone, and returns the rows' radii only if one of them was 0.
#[test]
fn footprints_are_the_pixels_and_choose_the_unset_radii() {
    let scene = scene_from_json("furnace.gltf", &sppm_tests::gltf::furnace(0.5, 1.0));
    let s = IterationSettings {
        width: 16,
        height: 16,
        seed: 3,
        ..Default::default()
    };
    let (points, _) = camera_pass(&scene, &s, 0, 0, 0..0);
    assert_eq!(points.len(), 256);
    let side = 2.0 * 0.6f32.tan() / 16.0;
    let want = side / std::f32::consts::PI.sqrt();
    for p in &points {
        assert!(
            (p.footprint - want).abs() < 1e-3 * want,
            "pixel {}: {} vs {want}",
            p.pixel,
            p.footprint
        );
    }
    let mut radii = vec![0.0f32; 256];
    radii[5] = 0.01;
    let rule = FootprintRadius {
        scale: 2.0,
        max: 0.2,
    };
    let rows = choose_radii(&points, &mut radii, rule, 0..32);
    assert_eq!(rows.len(), 32);
    assert_eq!(radii[5], 0.01, "a radius chosen before stays");
    assert!(
        radii
            .iter()
            .enumerate()
            .all(|(i, &r)| i == 5 || (r - 2.0 * want).abs() < 1e-3 * want)
    );
    assert_eq!(&rows[..], &radii[..32]);
    // Nothing left to choose: nothing returned, nothing changed.
    let before = radii.clone();
    assert!(choose_radii(&points, &mut radii, rule, 0..32).is_empty());
    assert_eq!(radii, before);
    // The largest radius bounds it, and stands in for an unknown footprint.
    let small = FootprintRadius {
        scale: 2.0,
        max: 0.05,
    };
    assert_eq!((small.radius(want), small.radius(0.0)), (0.05, 0.05));
    assert_eq!(small.radius(1e-9), 0.05 / 1024.0);
}

/// 16 x 16 pixels, four eye rays a pixel, the first two leaving points.
fn four_rays_two_points() -> IterationSettings {
    IterationSettings {
        width: 16,
        height: 16,
        seed: 11,
        eye_rays: 4,
        eye_points: 2,
        ..Default::default()
    }
}

/// More eye rays a region (`eye_rays` 4, the first `eye_points` 2 leaving
/// a point each), in the furnace of [`furnace_photon_pass`]: every pixel
/// has its two points, in pixel order; the Ld is the mean of the four
/// paths' (each from [`super::camera::eye_ray`]), still Le (1 + a); and a
/// region's photon sums, divided by its points as the coordinator does,
/// still give a^2 Le / (1 - a).
#[test]
fn more_eye_rays_keep_the_furnace() {
    let albedo = 0.5f64;
    let scene = scene_from_json(
        "furnace.gltf",
        &sppm_tests::gltf::furnace(albedo as f32, 1.0),
    );
    let s = four_rays_two_points();
    let (points, ld) = camera_pass(&scene, &s, 3, 3, 0..s.height);
    assert_eq!(points.len(), 512, "two points a pixel");
    assert!(points.windows(2).all(|w| w[0].pixel <= w[1].pixel));
    assert!(points.chunks(2).all(|p| p[0].pixel == p[1].pixel));
    // The Ld of pixel 37 is the mean of its four eye rays'.
    let by_hand: glam::Vec3 = (0..4)
        .map(|ray| super::camera::eye_ray(&scene, &s, (3, 3), 37, ray, true).ld)
        .sum::<glam::Vec3>()
        / 4.0;
    assert_eq!(ld[37 * 3..37 * 3 + 3], by_hand.to_array());
    let ld: Vec<f64> = ld.chunks_exact(3).map(|c| c[0] as f64).collect();
    let (m, se) = mean_se(&ld);
    assert!((m - (1.0 + albedo)).abs() < 4.0 * se, "Ld {m} (se {se})");

    let radius = 0.04f32;
    let pts = IterationPoints::new(std::sync::Arc::new(points), &[radius; 256]);
    let photons = 1_000_000u32;
    let mut partial = Partial::new(256, s.flux);
    partial.add_all(&trace_batch(&scene, &pts, &s, (3, 0, photons)));
    let d = partial.take().unwrap();
    let norm = 2f64.powi(s.flux.exponent)
        / (2.0 * photons as f64 * std::f64::consts::PI * (radius as f64).powi(2));
    let l: Vec<f64> = d.phi.iter().map(|p| p[0] as f64 * norm).collect();
    assert_eq!(l.len(), 256, "every region took photons");
    let (m, se) = mean_se(&l);
    let want = albedo * albedo / (1.0 - albedo);
    assert!(
        (m - want).abs() < 4.0 * se,
        "photon radiance {m} vs {want} (se {se})"
    );
    assert!(4.0 * se < 0.03 * want, "too noisy to test: se {se}");
}

/// A worker that owns only some rows' Ld (`eye_rays` 4, `eye_points` 2)
/// skips the rays past the points elsewhere, and gives the same points,
/// and the same Ld for its rows, as the pass that owns every row.
#[test]
fn rays_past_the_points_are_only_traced_for_the_rows_ld() {
    let scene = scene_from_json("furnace.gltf", &sppm_tests::gltf::furnace(0.5, 1.0));
    let s = four_rays_two_points();
    let (all, ld_all) = camera_pass(&scene, &s, 3, 3, 0..s.height);
    let (part, ld_part) = camera_pass(&scene, &s, 3, 3, 5..9);
    assert_eq!(all.len(), part.len());
    let same = |a: &VisiblePoint, b: &VisiblePoint| format!("{a:?}") == format!("{b:?}");
    assert!(
        all.iter().zip(&part).all(|(a, b)| same(a, b)),
        "the same points"
    );
    assert_eq!(ld_part[..], ld_all[5 * 16 * 3..9 * 16 * 3]);
}
