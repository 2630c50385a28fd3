//! The merge: properties of the radius reduction and of the radiance
//! estimate (the order independence of the sums is `partial`'s test).

use super::*;
use proptest::prelude::*;

fn region() -> impl Strategy<Value = Region> {
    (
        0.0f64..1e9,
        1e-30f64..1e6,
        prop::array::uniform3(0.0f64..1e12),
    )
        .prop_map(|(n, r2, tau)| Region { n, r2, tau })
}

proptest! {
    /// The radius never grows; N grows by alpha M; tau stays finite and
    /// non-negative; M = 0 changes nothing (N + M = 0 never divides).
    #[test]
    fn merge_properties(r in region(), phi in prop::array::uniform3(0.0f64..1e9), m in 0u64..1_000_000, alpha in 0.01f64..0.99, steps in 1u32..=64) {
        let out = merge(r, phi, m as f64, alpha, steps);
        prop_assert!(out.r2 <= r.r2);
        prop_assert!(out.r2 > 0.0);
        if m == 0 {
            prop_assert_eq!(out, r);
        } else {
            prop_assert!((out.n - (r.n + alpha * m as f64)).abs() <= 1e-9 * out.n.max(1.0));
        }
        for c in 0..3 {
            prop_assert!(out.tau[c].is_finite() && out.tau[c] >= 0.0);
        }
    }
}

#[test]
fn a_fresh_region_shrinks_by_alpha() {
    let r = Region {
        n: 0.0,
        r2: 4.0,
        tau: [0.0; 3],
    };
    let out = merge(r, [2.0, 1.0, 0.0], 10.0, 0.7, 1);
    assert_eq!(out.n, 7.0);
    assert!((out.r2 - 2.8).abs() < 1e-12);
    assert!((out.tau[0] - 1.4).abs() < 1e-12);
    // N = 0 and M = 0: nothing happens, nothing divides by zero.
    assert_eq!(merge(r, [1.0; 3], 0.0, 0.7, 1), r);
    assert_eq!(merge(r, [1.0; 3], 0.0, 0.7, 8), r);
}

/// 10^5 reductions of a region that always receives photons: the radius
/// stays positive and normal, the flux finite.
#[test]
fn many_reductions_never_underflow() {
    let mut r = Region {
        n: 0.0,
        r2: 1e-6,
        tau: [0.0; 3],
    };
    for _ in 0..100_000 {
        r = merge(r, [1e-3; 3], 3.0, 0.7, 1);
        assert!(r.r2 >= f64::MIN_POSITIVE && r.tau[0].is_finite());
    }
    // At the edge of the normal range the reduction is held, not flushed to 0.
    let tiny = Region {
        n: 0.0,
        r2: f64::MIN_POSITIVE * 1.5,
        tau: [1.0; 3],
    };
    let out = merge(tiny, [1.0; 3], 1.0, 0.01, 1);
    assert_eq!(out.r2, tiny.r2);
    assert_eq!(out.tau, [2.0; 3]);
}

#[test]
fn radiance_is_ld_per_iteration_plus_density() {
    let mut r = Regions::new(1, 1, 1.0, 0.5);
    r.add_ld(0, &[2.0, 4.0, 6.0]);
    // pi in units of 2^-40.
    let q = (std::f64::consts::PI * 2f64.powi(40)).round() as i128;
    let sums = IterationSums {
        phi: vec![[q; 3]],
        bias: vec![[0; 3]],
        m: vec![2],
    };
    r.merge_iteration(&sums, FluxUnit { exponent: -40 }, 10);
    // N' = 1, R2' = 0.5, tau' = pi * 0.5; L = Ld + tau / (10 pi 0.5) = Ld + 0.1.
    let img = r.image();
    assert!(
        (img.rgb[0] - 2.1).abs() < 1e-6 && (img.rgb[2] - 6.1).abs() < 1e-6,
        "{:?}",
        img.rgb
    );
}

/// Partials of random regions over an image of `pixels`, one a seed.
fn partials(pixels: u32, seeds: &[u64]) -> Vec<sppm_proto::iteration::RegionSums> {
    seeds
        .iter()
        .map(|&seed| {
            let mut x = seed | 1;
            let mut next = move || {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                x
            };
            let mut p = sppm_proto::iteration::RegionSums::default();
            for j in 0..pixels {
                if next() % 3 == 0 {
                    p.regions.push(j);
                    p.m.push(1 + (next() % 9) as u32);
                    p.phi.push([0; 3].map(|_| (next() >> 20) as i64));
                    p.bias
                        .push([0; 3].map(|_| (next() >> 21) as i64 - (1 << 42)));
                }
            }
            p
        })
        .collect()
}

/// The one pass (sums stripe by stripe, merged at once) gives the same
/// statistics to the bit as the sum of the partials merged after, over
/// several iterations, with a partial taken out again, on an image that is
/// no whole number of the pass's stripes.
#[test]
fn the_one_pass_merge_is_the_sum_then_the_merge() {
    let (w, h) = (97, 61);
    let unit = FluxUnit { exponent: -44 };
    let mut apart = Regions::new(w, h, 0.05, 0.7);
    let mut one = apart.clone();
    for it in 0..4u64 {
        let ps = partials(w * h, &[it * 3 + 1, it * 3 + 2, it * 3 + 3]);
        let ld: Vec<f32> = (0..w * h * 3).map(|k| (k % 7) as f32 * 0.25).collect();
        apart.add_ld(0, &ld);
        one.add_ld(0, &ld);
        // The last partial brought twice, and taken out once.
        let plus = [&ps[0], &ps[1], &ps[2], &ps[2]];
        let sums = partial::sum_partials((w * h) as usize, plus, [&ps[2]]);
        apart.merge_iteration(&sums, unit, 1000);
        one.merge_partials(&partial::signed(plus, [&ps[2]]), unit, 1000);
        assert!(apart == one, "iteration {it}: the statistics differ");
    }
    assert!(apart.regions.iter().any(|r| r.tau[0] > 0.0));
}

/// Radii chosen by footprints: a worker's rows set each region still at
/// R2 = 0 to the square of its radius, a 0 (no visible point) leaves the
/// region unset, a region already chosen keeps its own; and an unset
/// region with no photons merges to itself and images to its direct light.
#[test]
fn footprints_choose_only_the_regions_without_a_radius() {
    let mut r = Regions::new(2, 3, 0.0, 0.7);
    r.regions[3].r2 = 0.25;
    r.choose_radii(1, &[0.5, 0.0, 2.0, 3.0]);
    let r2: Vec<f64> = r.regions.iter().map(|g| g.r2).collect();
    assert_eq!(r2, [0.0, 0.0, 0.25, 0.25, 4.0, 9.0]);
    assert_eq!(r.radii_chosen(3.0), (4, 2.0, 1));
    let unset = r.regions[0];
    assert_eq!(merge(unset, [0.0; 3], 0.0, 0.7, 1), unset);
    r.add_ld(0, &[1.0; 18]);
    let none = IterationSums {
        phi: vec![[0; 3]; 6],
        bias: vec![[0; 3]; 6],
        m: vec![0; 6],
    };
    r.merge_iteration(&none, FluxUnit { exponent: 0 }, 10);
    assert_eq!(r.region_image().rgb[..3], [1.0, 1.0, 1.0]);
}

/// The radius schedule where N > 0 and M > 0, where wrong formulas no
/// longer agree (a ratio of alpha every time, N + M for N', the ratio
/// upside down, tau not scaled): three iterations of one region through
/// [`Regions::merge_iteration`], each step's N, R^2 and tau worked out by
/// hand below from Hachisuka & Jensen (2008, eqs. 6-11), at alpha 0.5 and
/// 0.7, and the radiance tau / (pi R^2 N_e) at the end.
#[test]
fn the_radius_schedule_matches_the_hand_worked_steps() {
    // (M, Phi) each iteration, and by hand after it: (N, R^2, tau).
    type Step = (u64, i128, f64, f64, f64);
    let schedules: [(f64, [Step; 3]); 2] = [
        (
            0.5,
            [
                // N = 0 + 0.5*2 = 1; ratio (0+1)/(0+2) = 1/2; R^2 = 1/2;
                // tau = (0 + 8) / 2 = 4.
                (2, 8, 1.0, 0.5, 4.0),
                // N = 1 + 1.5 = 2.5; ratio 2.5/4 = 5/8; R^2 = 5/16;
                // tau = (4 + 12) 5/8 = 10.
                (3, 12, 2.5, 0.3125, 10.0),
                // N = 2.5 + 2.5 = 5; ratio 5/7.5 = 2/3; R^2 = 5/24;
                // tau = (10 + 5) 2/3 = 10.
                (5, 5, 5.0, 5.0 / 24.0, 10.0),
            ],
        ),
        (
            0.7,
            [
                // N = 7; ratio 7/10; R^2 = 0.7; tau = 20 * 0.7 = 14.
                (10, 20, 7.0, 0.7, 14.0),
                // N = 7 + 7 = 14; ratio 14/17; R^2 = 0.7*14/17 = 9.8/17;
                // tau = (14 + 3) 14/17 = 14.
                (10, 3, 14.0, 9.8 / 17.0, 14.0),
                // N = 14 + 2.8 = 16.8; ratio 16.8/18 = 14/15;
                // R^2 = 9.8/17 * 14/15 = 137.2/255; tau = (14 + 1) 14/15 = 14.
                (4, 1, 16.8, 137.2 / 255.0, 14.0),
            ],
        ),
    ];
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
    for (alpha, steps) in schedules {
        // R = 1, so R^2 = 1 before the first iteration.
        let mut r = Regions::new(1, 1, 1.0, alpha);
        for (i, &(m, phi, n, r2, tau)) in steps.iter().enumerate() {
            let sums = IterationSums {
                phi: vec![[phi, 2 * phi, 0]],
                bias: vec![[0; 3]],
                m: vec![m],
            };
            r.merge_iteration(&sums, FluxUnit { exponent: 0 }, 100);
            let g = r.regions[0];
            assert!(
                close(g.n, n) && close(g.r2, r2) && close(g.tau[0], tau),
                "alpha {alpha}, iteration {i}: N {} R^2 {} tau {} against {n} {r2} {tau}",
                g.n,
                g.r2,
                g.tau[0]
            );
            assert!(close(g.tau[1], 2.0 * tau) && g.tau[2] == 0.0);
        }
        // 300 photons emitted in all; no direct light.
        let (r2, tau) = (steps[2].3, steps[2].4);
        let l = r.region_image().rgb[0] as f64;
        let expected = tau / (std::f64::consts::PI * r2 * 300.0);
        assert!(
            (l - expected).abs() <= 1e-6 * expected,
            "{l} against {expected}"
        );
    }
}

/// An iteration counted as k steps shrinks a radius as k iterations of a
/// k-th of its photons would (the schedule by photons, `--radius-photons`),
/// from a fresh region and from one well under way; N is the same either
/// way. With one step a region's R^2 after i iterations does not depend
/// on the photons an iteration (the schedule by iterations it replaces).
#[test]
fn steps_shrink_a_radius_as_that_many_iterations() {
    let close = |a: f64, b: f64| (a - b).abs() <= 1e-12 * b.abs().max(1.0);
    for start in [0.0, 37.5] {
        let r = Region {
            n: start,
            r2: 1.0,
            tau: [0.0; 3],
        };
        for (k, m) in [(2u32, 10.0), (16, 3.0), (64, 1000.0)] {
            let big = merge(r, [0.0; 3], k as f64 * m, 0.7, k);
            let small = (0..k).fold(r, |r, _| merge(r, [0.0; 3], m, 0.7, 1));
            assert!(
                close(big.r2, small.r2) && close(big.n, small.n),
                "N {start}, {k} steps of {m}: {big:?} against {small:?}"
            );
        }
    }
    // One step an iteration: 4 iterations of 10 or of 1000 photons end at
    // the same radius from a fresh region.
    let r = Region {
        n: 0.0,
        r2: 1.0,
        tau: [0.0; 3],
    };
    let after = |m: f64| (0..4).fold(r, |r, _| merge(r, [0.0; 3], m, 0.7, 1)).r2;
    assert!(close(after(10.0), after(1000.0)));
    // The flux inside R, scaled to R2' once: tau' = (tau + Phi) R2' / R2.
    let out = merge(r, [3.0; 3], 640.0, 0.7, 64);
    assert!(close(out.tau[0], 3.0 * out.r2));
}

/// A region of `points` visible points an iteration (`--eye-points`)
/// merges the mean of its points' sums: the same statistics as one point
/// that took a `points`-th of them.
#[test]
fn a_regions_points_merge_as_their_mean() {
    let sums = |phi: i128, m: u64| IterationSums {
        phi: vec![[phi, phi, 0]],
        bias: vec![[0; 3]],
        m: vec![m],
    };
    let unit = FluxUnit { exponent: 0 };
    let mut four = Regions::new(1, 1, 1.0, 0.7).with_schedule(3, 4);
    let mut one = Regions::new(1, 1, 1.0, 0.7).with_schedule(3, 1);
    for (phi, m) in [(40, 12), (8, 4), (100, 36)] {
        four.merge_iteration(&sums(phi, m), unit, 50);
        one.merge_iteration(&sums(phi / 4, m / 4), unit, 50);
    }
    assert_eq!(four.regions, one.regions);
    assert_eq!(four.region_image().rgb, one.region_image().rgb);
}
