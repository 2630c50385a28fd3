//! Every BSDF: sampling agrees with eval and pdf (chi-square over a
//! (cos theta, phi) grid), energy is conserved, reciprocity holds.

use super::*;
use crate::sampling::{Purpose, Stream};
use std::f32::consts::PI;

fn dir(cos_theta: f32, phi: f32) -> Vec3 {
    let s = (1.0 - cos_theta * cos_theta).max(0.0).sqrt();
    Vec3::new(s * phi.cos(), s * phi.sin(), cos_theta)
}

fn stream(i: u64) -> Stream {
    Stream::new(12345, Purpose::PathTracer, i, 0)
}

fn glossy_cases() -> Vec<(&'static str, Bsdf)> {
    let pbr = |base: Vec3, metallic: f32, roughness: f32| {
        Bsdf::Pbr(Pbr {
            base,
            metallic,
            alpha: (roughness * roughness).max(MIN_ALPHA),
            f0_dielectric: Vec3::splat(0.04),
            f90_dielectric: 1.0,
        })
    };
    vec![
        (
            "lambert",
            Bsdf::Lambert(Lambert {
                albedo: Vec3::new(0.9, 0.5, 0.1),
            }),
        ),
        ("pbr plastic rough", pbr(Vec3::new(0.8, 0.2, 0.2), 0.0, 0.8)),
        (
            "pbr plastic glossy",
            pbr(Vec3::new(0.8, 0.8, 0.8), 0.0, 0.3),
        ),
        ("pbr metal", pbr(Vec3::new(0.95, 0.64, 0.54), 1.0, 0.4)),
        ("pbr half metal", pbr(Vec3::new(0.5, 0.5, 0.9), 0.5, 0.6)),
    ]
}

/// Upper 1e-6 tail of chi-square with `df` degrees of freedom
/// (Wilson-Hilferty: z = 4.75).
fn chi2_threshold(df: f64) -> f64 {
    let z = 4.75;
    let t = 1.0 - 2.0 / (9.0 * df) + z * (2.0 / (9.0 * df)).sqrt();
    df * t * t * t
}

/// Pearson's test of the sample directions against the density `pdf`
/// integrated over each bin, bins with small expectations pooled.
#[test]
fn sampling_matches_pdf_chi_square() {
    const NT: usize = 10;
    const NP: usize = 20;
    const N: usize = 200_000;
    for (name, bsdf) in glossy_cases() {
        for (k, cos_o) in [0.9f32, 0.5, 0.15].into_iter().enumerate() {
            let wo = dir(cos_o, 0.3);
            let mut observed = [0f64; NT * NP];
            let mut s = stream(k as u64);
            let mut escaped = 0usize;
            for _ in 0..N {
                match bsdf.sample(wo, s.next_2d(), s.next_f32()) {
                    Some(b) if b.wi.z > 0.0 => {
                        let t = ((b.wi.z * NT as f32) as usize).min(NT - 1);
                        let mut phi = b.wi.y.atan2(b.wi.x);
                        if phi < 0.0 {
                            phi += 2.0 * PI;
                        }
                        let p = ((phi / (2.0 * PI) * NP as f32) as usize).min(NP - 1);
                        observed[t * NP + p] += 1.0;
                    }
                    _ => escaped += 1,
                }
            }
            // Expected counts: integrate pdf over each bin (d omega = d cos d phi).
            let mut expected = [0f64; NT * NP];
            let sub = 12;
            for t in 0..NT {
                for p in 0..NP {
                    let mut sum = 0.0f64;
                    for i in 0..sub {
                        for j in 0..sub {
                            let c = (t as f32 + (i as f32 + 0.5) / sub as f32) / NT as f32;
                            let ph =
                                (p as f32 + (j as f32 + 0.5) / sub as f32) / NP as f32 * 2.0 * PI;
                            sum += bsdf.pdf(wo, dir(c, ph)) as f64;
                        }
                    }
                    let area = (1.0 / NT as f64) * (2.0 * PI as f64 / NP as f64);
                    expected[t * NP + p] = sum / (sub * sub) as f64 * area * N as f64;
                }
            }
            let total_expected: f64 = expected.iter().sum();
            // The pdf integrates to what the sampler keeps (below-horizon
            // microfacet samples are rejected).
            assert!(
                (total_expected - (N - escaped) as f64).abs() < 0.02 * N as f64,
                "{name} cos_o {cos_o}: pdf integrates to {total_expected}, sampler kept {}",
                N - escaped
            );
            let (mut chi2, mut df, mut pool_o, mut pool_e) = (0.0, 0usize, 0.0, 0.0);
            for (o, e) in observed.iter().zip(expected.iter()) {
                if *e < 20.0 {
                    pool_o += o;
                    pool_e += e;
                } else {
                    chi2 += (o - e) * (o - e) / e;
                    df += 1;
                }
            }
            if pool_e >= 20.0 {
                chi2 += (pool_o - pool_e) * (pool_o - pool_e) / pool_e;
                df += 1;
            }
            let limit = chi2_threshold((df - 1) as f64);
            assert!(
                chi2 < limit,
                "{name} cos_o {cos_o}: chi2 {chi2:.1} >= {limit:.1} (df {df})"
            );
        }
    }
}

/// The sampled weight's mean equals the directional albedo integrated by
/// stratified quadrature of f cos, and never exceeds 1.
#[test]
fn energy_is_conserved_and_weights_match_eval() {
    for (name, bsdf) in glossy_cases() {
        for cos_o in [1.0f32, 0.7, 0.3, 0.15, 0.05] {
            let wo = dir(cos_o, 1.1);
            let n = 400_000;
            let mut s = stream(99);
            let mut mean = Vec3::ZERO.as_dvec3();
            for _ in 0..n {
                if let Some(b) = bsdf.sample(wo, s.next_2d(), s.next_f32()) {
                    let w = b.weight;
                    let check = bsdf.eval(wo, b.wi) * b.wi.z / b.pdf;
                    assert!((w - check).abs().max_element() <= 1e-4 * check.max_element().max(1.0));
                    mean += w.as_dvec3();
                }
            }
            mean /= n as f64;
            // Midpoint rule in (theta, phi), d omega = sin theta d theta d phi,
            // fine enough for the sharpest lobe tested (alpha 0.09).
            let (mt, mp) = (1500, 400);
            let mut quad = Vec3::ZERO.as_dvec3();
            for i in 0..mt {
                let theta = (i as f64 + 0.5) / mt as f64 * std::f64::consts::FRAC_PI_2;
                let (st, ct) = theta.sin_cos();
                for j in 0..mp {
                    let ph = (j as f32 + 0.5) / mp as f32 * 2.0 * PI;
                    let wi = dir(ct as f32, ph);
                    quad += bsdf.eval(wo, wi).as_dvec3() * ct * st;
                }
            }
            quad *=
                std::f64::consts::FRAC_PI_2 / mt as f64 * 2.0 * std::f64::consts::PI / mp as f64;
            let tol = 0.02 * quad.max_element().max(0.05);
            assert!(
                (mean - quad).abs().max_element() < tol,
                "{name} cos_o {cos_o}: sampled {mean:?} vs quadrature {quad:?}"
            );
            // glTF's Appendix B mixes diffuse and specular by the Fresnel of
            // the half vector, not by the specular lobe's directional albedo,
            // so a bright, smooth dielectric reflects more than it receives
            // at grazing incidence (measured: 1.053 at cos 0.15 and 1.12 at
            // 0.05 for base 0.8, roughness 0.3). That is the specified model,
            // kept as the conventions ask; that one case is allowed 1.13 at
            // cos_o < 0.3, every other material and angle conserves energy,
            // and Lambert's albedo is its base colour exactly.
            if name == "lambert" {
                let want = Vec3::new(0.9, 0.5, 0.1).as_dvec3();
                assert!(
                    (quad - want).abs().max_element() < 1e-3,
                    "lambert cos_o {cos_o}: albedo {quad:?}, not its colour"
                );
            }
            let allowed = if name == "pbr plastic glossy" && cos_o < 0.3 {
                1.13
            } else {
                1.0 + 1e-3
            };
            assert!(
                quad.max_element() <= allowed,
                "{name} cos_o {cos_o}: albedo {quad:?}"
            );
        }
    }
}

#[test]
fn reciprocity() {
    let mut s = stream(5);
    for (name, bsdf) in glossy_cases() {
        for _ in 0..1000 {
            let a = dir(s.next_f32().max(1e-3), s.next_f32() * 2.0 * PI);
            let b = dir(s.next_f32().max(1e-3), s.next_f32() * 2.0 * PI);
            let (fab, fba) = (bsdf.eval(a, b), bsdf.eval(b, a));
            assert!(
                (fab - fba).abs().max_element() <= 1e-4 * fab.max_element().max(1e-3),
                "{name}: f(a,b) {fab} != f(b,a) {fba}"
            );
        }
    }
}

#[test]
fn mirror_reflects_with_constant_weight() {
    let m = Bsdf::Mirror(Mirror {
        color: Vec3::splat(0.95),
    });
    for c in [1.0f32, 0.5, 0.01] {
        let wo = dir(c, 0.7);
        let b = m.sample(wo, Vec2::ZERO, 0.5).unwrap();
        assert!(b.delta && (b.wi - Vec3::new(-wo.x, -wo.y, wo.z)).length() < 1e-6);
        assert_eq!(b.weight, Vec3::splat(0.95));
    }
    assert!(m.sample(dir(-0.5, 0.0), Vec2::ZERO, 0.5).is_none());
}

/// The share of reflected samples is F, refraction obeys Snell's law in
/// both directions, and the total weight is 1 (no energy created or lost).
#[test]
fn dielectric_splits_by_fresnel_and_obeys_snell() {
    let glass = Dielectric {
        eta: 1.5,
        thin: false,
    };
    assert!((fresnel_dielectric(1.0, 1.5) - 0.04).abs() < 1e-6);
    assert_eq!(fresnel_dielectric(0.2, 1.0 / 1.5), 1.0); // beyond the critical angle
    for (cos_o, eta_rel) in [(0.8f32, 1.5f32), (-0.9, 1.0 / 1.5), (0.1, 1.5)] {
        let wo = dir(cos_o, 0.4);
        let f = fresnel_dielectric(cos_o.abs(), eta_rel);
        let n = 100_000;
        let mut reflected = 0;
        let mut s = stream(3);
        for _ in 0..n {
            let b = glass.sample(wo, s.next_f32()).unwrap();
            assert_eq!(b.weight, Vec3::ONE);
            if b.wi.z * wo.z > 0.0 {
                reflected += 1;
            } else {
                let sin_o = (1.0 - wo.z * wo.z).sqrt();
                let sin_i = (1.0 - b.wi.z * b.wi.z).sqrt();
                assert!((sin_o - eta_rel * sin_i).abs() < 1e-5, "Snell");
                // Refracting back retraces the path (reciprocity of Snell).
                let back = glass.sample(b.wi, 1.0).unwrap();
                assert!((back.wi - wo).length() < 1e-4);
            }
        }
        let share = reflected as f32 / n as f32;
        let sigma = (f * (1.0 - f) / n as f32).sqrt();
        assert!(
            (share - f).abs() < 5.0 * sigma + 1e-6,
            "reflected {share} vs F {f}"
        );
    }
    let thin = Dielectric {
        eta: 1.5,
        thin: true,
    };
    let wo = dir(0.6, 0.0);
    let t = thin.sample(wo, 0.99).unwrap();
    assert!(
        (t.wi + wo).length() < 1e-6,
        "thin glass passes straight through"
    );
}
