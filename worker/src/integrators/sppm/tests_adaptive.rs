//! The adaptive photon chains (`adaptive`) against the white furnace and
//! against themselves: the photon radiance is the furnace's, whatever
//! share of the photons the camera sees, and any split of the chains'
//! photons into batches gives the same sums.

use super::tests::mean_se;
use super::*;
use crate::integrators::pt::tests::scene_from_json;
use sppm_proto::iteration::PhotonChains;

/// The furnace of `tests::furnace_photon_pass` (albedo 0.8, Le = 1), its
/// 16 x 16 visible points on the back face with disks of 0.04 m: most
/// photon paths deposit into none of them. The photon radiance is
/// a^2 / (1 - a) at every point, with uniform photons and with the
/// chains; each iteration's chains start afresh, so the iterations'
/// image means are independent and their spread is the estimate's noise
/// (a pixel's neighbours share a chain's states, so the pixels' spread is
/// not).
#[test]
fn adaptive_photons_keep_the_furnace() {
    let albedo = 0.8f64;
    let scene = scene_from_json(
        "furnace.gltf",
        &sppm_tests::gltf::furnace(albedo as f32, 1.0),
    );
    let photons = 200_000u32;
    let s = IterationSettings {
        width: 16,
        height: 16,
        seed: 11,
        photon_chains: Some(PhotonChains {
            length: 4096,
            photons: photons as u64,
        }),
        ..Default::default()
    };
    let radius = 0.04f32;
    let area = std::f64::consts::PI * (radius as f64).powi(2);
    let mut means = Vec::new();
    let (mut visible, mut uniform) = (0, 0);
    for iteration in 0..8 {
        let (points, _) = camera_pass(&scene, &s, iteration, iteration, 0..s.height);
        assert_eq!(points.len(), 256);
        let pts = IterationPoints::new(std::sync::Arc::new(points), &[radius; 256]);
        let mut partial = Partial::new(256, s.flux);
        partial.add_all(&trace_batch(&scene, &pts, &s, (iteration, 0, photons)));
        let d = partial.take().unwrap();
        let sum: f64 = d.phi.iter().map(|p| p[0] as f64).sum();
        means.push(sum * 2f64.powi(s.flux.exponent) / (photons as f64 * area * 256.0));
        for c in 0..photons.div_ceil(4096) as u64 {
            let n = adaptive::trace_chain(
                (&scene, &pts, &s),
                (s.photon_chains.unwrap(), iteration, c),
                (0, 0),
                &mut |_| {},
            );
            (visible, uniform) = (visible + n.visible, uniform + n.uniform);
            assert!(n.accepted <= n.mutated && n.mutated + n.visible == n.uniform);
        }
    }
    let share = visible as f64 / uniform as f64;
    assert!(
        (0.02..0.5).contains(&share),
        "the camera sees a small share of the paths: {share}"
    );
    let (m, se) = mean_se(&means);
    let want = albedo * albedo / (1.0 - albedo);
    assert!(
        (m - want).abs() < 4.0 * se,
        "photon radiance {m} vs {want} (se {se})"
    );
    assert!(4.0 * se < 0.03 * want, "too noisy to test: se {se}");
}

/// Photons of chains of 1,000 steps (20,000 photons, the last chain
/// whole) traced as one batch, or as batches that cut chains anywhere,
/// out of order into three partials: the same bits. A chain cut by a
/// batch is traced whole by each batch that has a step of it, and each
/// deposits its own steps.
#[test]
fn any_split_of_the_chains_gives_the_same_sums() {
    let scene = scene_from_json("furnace.gltf", &sppm_tests::gltf::furnace(0.7, 1.0));
    for length in [1_000, 3_000] {
        let s = IterationSettings {
            width: 8,
            height: 8,
            seed: 5,
            flux: FluxUnit { exponent: -36 },
            photon_chains: Some(PhotonChains {
                length,
                photons: 20_000,
            }),
            ..Default::default()
        };
        let (points, _) = camera_pass(&scene, &s, 3, 3, 0..s.height);
        let pts = IterationPoints::new(std::sync::Arc::new(points), &[0.1; 64]);
        let mut whole = Partial::new(64, s.flux);
        whole.add_all(&trace_batch(&scene, &pts, &s, (3, 0, 20_000)));
        let whole = whole.take().unwrap();
        assert_eq!(whole.regions.len(), 64, "every region has photons");
        let cuts = [0u64, 999, 1_000, 7_300, 12_345, 12_346, 20_000];
        let apart = super::tests::traced_apart((&scene, &pts, &s), 3, &cuts, 64);
        assert_eq!(apart, whole, "chains of {length}");
        // And not the uniform photons' sums: the chains are traced.
        let uniform = IterationSettings {
            photon_chains: None,
            ..s
        };
        let mut u = Partial::new(64, s.flux);
        u.add_all(&trace_batch(&scene, &pts, &uniform, (3, 0, 20_000)));
        assert_ne!(u.take().unwrap(), whole);
    }
}

/// Where no photon reaches a visible point (every radius 0), a chain
/// finds no state and deposits nothing: no NaN, no division by zero.
#[test]
fn a_chain_that_sees_nothing_deposits_nothing() {
    let scene = scene_from_json("furnace.gltf", &sppm_tests::gltf::furnace(0.5, 1.0));
    let s = IterationSettings {
        width: 4,
        height: 4,
        photon_chains: Some(PhotonChains {
            length: 256,
            photons: 1_000,
        }),
        ..Default::default()
    };
    let (points, _) = camera_pass(&scene, &s, 0, 0, 0..s.height);
    let pts = IterationPoints::new(std::sync::Arc::new(points), &[0.0; 16]);
    let mut p = Partial::new(16, s.flux);
    p.add_all(&trace_batch(&scene, &pts, &s, (0, 0, 1_000)));
    assert!(p.take().unwrap().regions.is_empty());
    let chains = s.photon_chains.unwrap();
    let n = adaptive::trace_chain((&scene, &pts, &s), (chains, 0, 3), (0, 1_000), &mut |_| {
        panic!("a deposit")
    });
    assert_eq!(
        (n.uniform, n.visible, n.mutated, n.with_state),
        (232, 0, 0, 0)
    );
}

/// The uniform photons count those that deposit into a visible point
/// (what `--photon-sampler auto` decides on) as the chains count their
/// uniform samples, which are the same photons: the same number, for
/// the batch whole or cut anywhere.
#[test]
fn uniform_photons_count_those_seen_as_the_chains_do() {
    let scene = scene_from_json("furnace.gltf", &sppm_tests::gltf::furnace(0.8, 1.0));
    let photons = 50_000u32;
    let chains = PhotonChains {
        length: 4096,
        photons: photons as u64,
    };
    let s = IterationSettings {
        width: 16,
        height: 16,
        seed: 11,
        ..Default::default()
    };
    let (points, _) = camera_pass(&scene, &s, 2, 2, 0..s.height);
    let pts = IterationPoints::new(std::sync::Arc::new(points), &[0.04; 256]);
    let whole = trace_batch(&scene, &pts, &s, (2, 0, photons)).counts;
    assert_eq!(whole.uniform, photons as u64);
    let chained = (0..photons.div_ceil(chains.length) as u64)
        .map(|c| {
            let at = (&scene, &pts, &s);
            adaptive::trace_chain(at, (chains, 2, c), (0, 0), &mut |_| {}).visible
        })
        .sum::<u64>();
    assert_eq!(whole.visible, chained);
    assert!(
        whole.visible > 100 && whole.visible < photons as u64 / 2,
        "a small share seen: {} of {photons}",
        whole.visible
    );
    let cut: u64 = [(0, 777), (777, 29_223), (30_000, 20_000)]
        .into_iter()
        .map(|(first, count)| {
            trace_batch(&scene, &pts, &s, (2, first, count))
                .counts
                .visible
        })
        .sum();
    assert_eq!(cut, whole.visible);
}
