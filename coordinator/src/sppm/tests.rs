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
    fn merge_properties(r in region(), phi in prop::array::uniform3(0.0f64..1e9), m in 0u64..1_000_000, alpha in 0.01f64..0.99) {
        let out = merge(r, phi, m, alpha);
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
    let out = merge(r, [2.0, 1.0, 0.0], 10, 0.7);
    assert_eq!(out.n, 7.0);
    assert!((out.r2 - 2.8).abs() < 1e-12);
    assert!((out.tau[0] - 1.4).abs() < 1e-12);
    // N = 0 and M = 0: nothing happens, nothing divides by zero.
    assert_eq!(merge(r, [1.0; 3], 0, 0.7), r);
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
        r = merge(r, [1e-3; 3], 3, 0.7);
        assert!(r.r2 >= f64::MIN_POSITIVE && r.tau[0].is_finite());
    }
    // At the edge of the normal range the reduction is held, not flushed to 0.
    let tiny = Region {
        n: 0.0,
        r2: f64::MIN_POSITIVE * 1.5,
        tau: [1.0; 3],
    };
    let out = merge(tiny, [1.0; 3], 1, 0.01);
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
