//! `--specular-paths`: the further camera rays of a pixel that sees a
//! mirror or glass (`camera::more_chains`), on cornell-box, whose ceiling
//! light is seen in a mirror sphere and through a glass one.

use super::camera::{chain_paths, gives_more_rays, sees_delta_first, sees_light};
use super::*;
use crate::integrators::camera_ray;
use crate::integrators::pt::tests::cornell;
use crate::integrators::visible::{delta_chain_emission, follow_to_diffuse_parts};
use crate::sampling::{Purpose, Stream};
use crate::scene::Scene;

/// The chain alone is the full path's chain: from the same numbers,
/// `delta_chain_emission` returns, to the bit, the emission that
/// `follow_to_diffuse_parts` met before its first non-delta vertex. And
/// the test is not empty: some rays see the light straight, some through
/// the sphere or the mirror.
#[test]
fn the_chain_alone_is_the_full_paths_chain() {
    let scene = cornell();
    let s = IterationSettings {
        width: 64,
        height: 64,
        seed: 3,
        ..Default::default()
    };
    let (mut straight, mut through) = (0, 0);
    for iteration in 0..64 {
        for pixel in 0..s.width * s.height {
            let (px, py) = (pixel % s.width, pixel / s.width);
            let mut rng = Stream::new(s.seed, Purpose::SppmCamera, iteration, pixel as u64);
            let (o, d) = camera_ray(&scene, &s.lens, (s.width, s.height), (px, py), &mut rng);
            let mut light = Stream::new(s.seed, Purpose::SppmLight, iteration, pixel as u64);
            let mut chain_rng = rng;
            let t =
                follow_to_diffuse_parts(&scene, o, d, 0, &mut rng, Some(&mut light), pixel, None);
            let chain = delta_chain_emission(&scene, o, d, 0, &mut chain_rng);
            assert_eq!(chain.to_array(), t.chain.to_array(), "pixel {pixel}");
            if chain != glam::Vec3::ZERO {
                if sees_delta_first(&scene, &s, pixel) {
                    through += 1;
                } else {
                    straight += 1;
                }
            }
        }
    }
    assert!(
        straight > 100 && through > 5,
        "straight {straight}, through {through}"
    );
}

/// Per pixel and iteration Ld of every pixel of a 32 x 32 camera pass,
/// channel 0.
fn ld_passes(scene: &Scene, s: &IterationSettings, iterations: u64) -> Vec<Vec<f64>> {
    (0..iterations)
        .map(|it| {
            let (_, ld) = camera_pass(scene, s, it, it, 0..s.height);
            ld.chunks_exact(3).map(|c| c[0] as f64).collect()
        })
        .collect()
}

/// More rays keep the mean and cut the noise: over 1,000 iterations the
/// 124 pixels (of 32 x 32) that see a mirror or glass first or the light
/// straight have the same total Ld with 1 and 8 paths (within 4 standard
/// errors, from the iterations' spread), and their summed per-pixel
/// variance falls to 0.127 of one path's with independent camera samples
/// (1/8 if all of it were the chains'; asked within 0.09-0.2) and to 0.062
/// with Sobol ones, whose further rays are stratified over the render
/// (asked under 0.2: rays that shared their samples would stay near 1);
/// the other pixels' Ld is the same to the bit.
#[test]
fn more_paths_keep_the_mean_and_cut_the_noise() {
    let scene = cornell();
    let all = |scene: &Scene, s: &IterationSettings, p: u32| gives_more_rays(scene, s, p);
    for (sobol, lo, hi) in [(false, 0.09, 0.2), (true, 0.0, 0.2)] {
        let one = IterationSettings {
            width: 32,
            height: 32,
            seed: 5,
            camera_sampler: if sobol {
                Sequence::Sobol
            } else {
                Sequence::Independent
            },
            ..Default::default()
        };
        let ratio = compare_paths(&scene, one, 1000, all);
        assert!(
            lo < ratio && ratio < hi,
            "Sobol {sobol}: variance ratio {ratio}"
        );
    }
}

/// The pixels flagged for the light alone (its edge on the ceiling, seen
/// straight, no mirror or glass first): the same mean with 8 paths, and
/// the light's coverage of the pixel, the one noise they have from the
/// chain, falls to 0.126 of one path's over their 15 pixels (independent
/// camera samples; 1/8 if every ray were independent; asked under 0.25).
#[test]
fn the_lights_edge_gets_the_rays_too() {
    let scene = cornell();
    let ratio = compare_paths(&scene, independent_32(1), 1000, light_only);
    assert!(ratio < 0.25, "variance ratio {ratio}");
}

/// 32 x 32, seed 9, independent camera samples, `paths` specular paths.
fn independent_32(paths: u32) -> IterationSettings {
    IterationSettings {
        width: 32,
        height: 32,
        seed: 9,
        camera_sampler: Sequence::Independent,
        specular_paths: paths,
        ..Default::default()
    }
}

/// The pixels flagged for the light alone: seen straight, no mirror or
/// glass first.
fn light_only(scene: &Scene, s: &IterationSettings, p: u32) -> bool {
    sees_light(scene, s, p) && !sees_delta_first(scene, s, p)
}

/// 1 against 8 paths over `n` iterations (the checks above): the pixels
/// that give no more rays are the same bits; returns the ratio of the
/// summed variances of the pixels `pick` names (some of them, at least 10
/// with a variance to cut).
fn compare_paths(
    scene: &Scene,
    one: IterationSettings,
    n: u64,
    pick: impl Fn(&Scene, &IterationSettings, u32) -> bool,
) -> f64 {
    let eight = IterationSettings {
        specular_paths: 8,
        ..one
    };
    compare_ld(scene, (one, eight), n, pick)
}

/// More eye rays keep the light's edge's chains: with 4 eye rays a pixel
/// (1 point) and 8 specular paths, the 15 pixels flagged for the light
/// alone have the mean of 1 eye ray's (within 4 standard errors) and
/// their chains are averaged over all 11 rays: the summed variance is
/// about 8 / 11 of one eye ray's (asked under 0.9). Averaging the 8 paths'
/// mean with 3 single eye rays' chains, as the pass did before, gives
/// (1/8 + 3) / 16 = 0.195 against 0.125: 1.56 of one eye ray's.
#[test]
fn more_eye_rays_share_the_chains() {
    let scene = cornell();
    let one = independent_32(8);
    let four = IterationSettings { eye_rays: 4, ..one };
    let ratio = compare_ld(&scene, (one, four), 1000, light_only);
    assert!(ratio < 0.9, "variance ratio {ratio}");
}

/// A light's edge gets `edge_paths`: with 64 edge paths and 8 specular
/// ones, the pixels whose test grid's chains differ (the ceiling light's
/// outline, and where the light is seen in the mirror and glass spheres)
/// have the same mean as with 8 (within 4 standard errors), and their
/// summed variance falls to about 8 / 64 of it (asked under 0.3): their
/// noise is the light's coverage. Every other pixel is the same bits.
#[test]
fn a_lights_edge_gets_the_edge_paths() {
    let scene = cornell();
    let eight = independent_32(8);
    let edge = IterationSettings {
        edge_paths: 64,
        ..eight
    };
    let at_edge = |scene: &Scene, s: &IterationSettings, p: u32| chain_paths(scene, s, p) == 64;
    let ratio = compare_ld(&scene, (eight, edge), 1000, at_edge);
    assert!(ratio < 0.3, "variance ratio {ratio}");
    // At 128 x 128 the light is several pixels wide: its inside, seen
    // whole by every test ray, keeps the specular paths.
    let big = IterationSettings {
        width: 128,
        height: 128,
        ..edge
    };
    let light: Vec<u32> = (0..128 * 128)
        .filter(|&p| sees_light(&scene, &big, p))
        .map(|p| chain_paths(&scene, &big, p))
        .collect();
    let (inside, outline) = (
        light.iter().filter(|&&n| n == 8),
        light.iter().filter(|&&n| n == 64),
    );
    assert!(inside.count() > 10 && outline.count() > 10, "{light:?}");
}

/// Without edge paths (`edge_paths` not over `specular_paths`),
/// `chain_paths` answers `gives_more_rays`'s question from its own grid
/// (the centre ray's delta test among them) for every pixel of a 64 x 64
/// cornell-box, where the mirror and glass spheres and the light all
/// show; and some pixels give each answer.
#[test]
fn chain_paths_without_edges_is_gives_more_rays() {
    let scene = cornell();
    let s = IterationSettings {
        width: 64,
        height: 64,
        ..independent_32(8)
    };
    let mut more = 0;
    for p in 0..64 * 64 {
        let want = if gives_more_rays(&scene, &s, p) { 8 } else { 1 };
        assert_eq!(chain_paths(&scene, &s, p), want, "pixel {p}");
        more += (want == 8) as u32;
    }
    assert!(
        more > 50 && more < 64 * 64 - 50,
        "{more} pixels give more rays"
    );
}

/// The Ld of settings `a` against `b` over `n` iterations: the same mean
/// over the pixels `pick` names (some of them, at least 10 with a variance
/// to cut), and, with the same eye rays, the same bits at the pixels that
/// average their chains over as many rays in both; returns `b`'s summed
/// per-pixel variance over `a`'s.
fn compare_ld(
    scene: &Scene,
    (one, eight): (IterationSettings, IterationSettings),
    n: u64,
    pick: impl Fn(&Scene, &IterationSettings, u32) -> bool,
) -> f64 {
    let (a, b) = (ld_passes(scene, &one, n), ld_passes(scene, &eight, n));
    let flagged: Vec<usize> = (0..1024)
        .filter(|&p| pick(scene, &eight, p as u32))
        .collect();
    let noisy = flagged
        .iter()
        .filter(|&&p| a.iter().any(|ld| ld[p] != a[0][p]))
        .count();
    assert!(
        noisy >= 10,
        "{} pixels picked, {noisy} of them noisy",
        flagged.len()
    );
    for p in 0..1024 {
        let p32 = p as u32;
        if one.eye_rays == eight.eye_rays
            && chain_paths(scene, &one, p32) == chain_paths(scene, &eight, p32)
        {
            for it in 0..n as usize {
                assert_eq!(a[it][p].to_bits(), b[it][p].to_bits(), "pixel {p}");
            }
        }
    }
    let totals = |v: &[Vec<f64>]| -> Vec<f64> {
        v.iter()
            .map(|ld| flagged.iter().map(|&p| ld[p]).sum())
            .collect()
    };
    let stats = |x: &[f64]| {
        let m = x.iter().sum::<f64>() / x.len() as f64;
        let var = x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (x.len() as f64 - 1.0);
        (m, var)
    };
    let ((ma, va), (mb, vb)) = (stats(&totals(&a)), stats(&totals(&b)));
    let se = ((va + vb) / n as f64).sqrt();
    let pixel_var = |v: &[Vec<f64>]| -> f64 {
        flagged
            .iter()
            .map(|&p| stats(&v.iter().map(|ld| ld[p]).collect::<Vec<_>>()).1)
            .sum()
    };
    let (pa, pb) = (pixel_var(&a), pixel_var(&b));
    eprintln!(
        "Camera sampler {:?}, flagged {}: total Ld {ma:.4} vs {mb:.4}, se {se:.4}; pixel variance {pa:.4} vs {pb:.4} ({:.3})",
        one.camera_sampler,
        flagged.len(),
        pb / pa
    );
    assert!((ma - mb).abs() < 4.0 * se, "{ma} vs {mb}, se {se}");
    pb / pa
}
