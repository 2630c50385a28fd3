//! The glTF 2.0 metallic-roughness BRDF (specification, Appendix B):
//!
//! ```text
//! f = mix(dielectric_brdf, metal_brdf, metallic)
//! dielectric_brdf = mix(c / pi, D V, F_d)    F_d = Schlick(f0_d, f90_d)
//! metal_brdf      = F_m D V                  F_m = Schlick(c, 1)
//! ```
//!
//! with D the GGX (Trowbridge-Reitz) distribution, alpha = roughness^2, and
//! V the height-correlated Smith visibility (G / (4 |n.l| |n.v|)).
//! `KHR_materials_specular` and `KHR_materials_ior` set f0_d and f90_d.
//! Sampled as a mixture of the diffuse cosine lobe and D(h) cos(theta_h).

use super::BsdfSample;
use crate::sampling::cosine_hemisphere;
use glam::{Vec2, Vec3};
use std::f32::consts::{FRAC_1_PI, PI};

/// Smallest GGX alpha: roughness 0 on a non-mirror stays a (very sharp)
/// glossy lobe, never a delta.
pub const MIN_ALPHA: f32 = 2e-3;

#[derive(Clone, Copy, Debug)]
pub struct Pbr {
    pub base: Vec3,
    pub metallic: f32,
    pub alpha: f32,
    /// Dielectric Fresnel at normal incidence, ((ior-1)/(ior+1))^2 * specular colour * specular.
    pub f0_dielectric: Vec3,
    /// Dielectric Fresnel at grazing incidence (the specular factor).
    pub f90_dielectric: f32,
}

#[inline]
fn schlick(f0: Vec3, f90: f32, cos: f32) -> Vec3 {
    let m = (1.0 - cos).clamp(0.0, 1.0);
    let m5 = (m * m) * (m * m) * m;
    f0 + (Vec3::splat(f90) - f0) * m5
}

impl Pbr {
    /// GGX normal distribution D(h).
    #[inline]
    fn d(&self, cos_h: f32) -> f32 {
        if cos_h <= 0.0 {
            return 0.0;
        }
        let a2 = self.alpha * self.alpha;
        let t = cos_h * cos_h * (a2 - 1.0) + 1.0;
        a2 / (PI * t * t)
    }

    /// Height-correlated Smith visibility V = G2 / (4 n.l n.v).
    #[inline]
    fn v(&self, nl: f32, nv: f32) -> f32 {
        let a2 = self.alpha * self.alpha;
        let gv = nl * (nv * nv * (1.0 - a2) + a2).sqrt();
        let gl = nv * (nl * nl * (1.0 - a2) + a2).sqrt();
        let s = gv + gl;
        if s > 0.0 { 0.5 / s } else { 0.0 }
    }

    /// Probability of sampling the specular lobe: its rough share of the
    /// reflected energy.
    #[inline]
    fn specular_probability(&self) -> f32 {
        if self.metallic >= 1.0 {
            return 1.0;
        }
        let lum = |c: Vec3| c.dot(Vec3::new(0.2126, 0.7152, 0.0722));
        let spec = self.metallic * lum(self.base)
            + (1.0 - self.metallic) * lum(self.f0_dielectric).max(0.04 * self.f90_dielectric);
        let diff = (1.0 - self.metallic) * lum(self.base);
        if spec + diff <= 0.0 {
            return 0.5;
        }
        (spec / (spec + diff)).clamp(0.1, 0.9)
    }

    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        let (nv, nl) = (wo.z, wi.z);
        if nv <= 0.0 || nl <= 0.0 {
            return Vec3::ZERO;
        }
        let h = (wo + wi).normalize();
        let vh = wo.dot(h).max(0.0);
        let dv = self.d(h.z) * self.v(nl, nv);
        let f_d = schlick(self.f0_dielectric, self.f90_dielectric, vh);
        let dielectric = (Vec3::ONE - f_d) * self.base * FRAC_1_PI + f_d * dv;
        let metal = schlick(self.base, 1.0, vh) * dv;
        dielectric.lerp(metal, self.metallic)
    }

    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if wo.z <= 0.0 || wi.z <= 0.0 {
            return 0.0;
        }
        let h = (wo + wi).normalize();
        let vh = wo.dot(h);
        let spec = if vh > 0.0 {
            self.d(h.z) * h.z / (4.0 * vh)
        } else {
            0.0
        };
        let p = self.specular_probability();
        p * spec + (1.0 - p) * wi.z * FRAC_1_PI
    }

    pub fn sample(&self, wo: Vec3, u: Vec2, uc: f32) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let wi = if uc < self.specular_probability() {
            // h ~ D(h) cos(theta_h): cos^2 = (1 - u) / (1 + (a^2 - 1) u).
            let a2 = self.alpha * self.alpha;
            let cos2 = (1.0 - u.x) / (1.0 + (a2 - 1.0) * u.x);
            let cos_h = cos2.max(0.0).sqrt();
            let sin_h = (1.0 - cos2).max(0.0).sqrt();
            let phi = 2.0 * PI * u.y;
            let h = Vec3::new(sin_h * phi.cos(), sin_h * phi.sin(), cos_h);
            2.0 * wo.dot(h) * h - wo
        } else {
            cosine_hemisphere(u)
        };
        if wi.z <= 0.0 {
            return None;
        }
        let pdf = self.pdf(wo, wi);
        if !(pdf > 0.0) || !pdf.is_finite() {
            return None;
        }
        let weight = self.eval(wo, wi) * wi.z / pdf;
        weight.is_finite().then_some(BsdfSample {
            wi,
            weight,
            pdf,
            delta: false,
        })
    }
}

/// The pieces of the BRDF against closed forms derived apart from the code
/// (not against `eval`, which the sampler also uses).
#[cfg(test)]
mod closed_forms {
    use super::*;

    fn pbr(alpha: f32) -> Pbr {
        Pbr {
            base: Vec3::ONE,
            metallic: 1.0,
            alpha,
            f0_dielectric: Vec3::splat(0.04),
            f90_dielectric: 1.0,
        }
    }

    /// Projected microfacet area is the macro surface's: the integral of
    /// D(h) cos(theta_h) over the hemisphere is 1, i.e. 2 pi times the
    /// integral of D(mu) mu over mu = cos(theta_h) in [0, 1] (midpoint
    /// rule, fine enough to resolve the sharpest lobe tested).
    #[test]
    fn ggx_is_normalised() {
        for alpha in [0.05f32, 0.2, 0.5, 1.0] {
            let p = pbr(alpha);
            let n = 2_000_000;
            let sum: f64 = (0..n)
                .map(|i| {
                    let mu = (i as f64 + 0.5) / n as f64;
                    p.d(mu as f32) as f64 * mu
                })
                .sum();
            let integral = 2.0 * std::f64::consts::PI * sum / n as f64;
            assert!(
                (integral - 1.0).abs() < 2e-3,
                "alpha {alpha}: integral of D cos = {integral}"
            );
        }
    }

    /// V = G2 / (4 n.l n.v) with Smith's height-correlated G2 = 1 / (1 +
    /// Lambda(v) + Lambda(l)) and GGX's Lambda(mu) = (sqrt(1 + alpha^2
    /// tan^2 theta) - 1) / 2 (Heitz 2014, eqs. 72 and 99): the code's
    /// rearranged form must agree.
    #[test]
    fn smith_visibility_is_the_height_correlated_g2() {
        let lambda = |alpha: f64, mu: f64| {
            let tan2 = (1.0 - mu * mu) / (mu * mu);
            ((1.0 + alpha * alpha * tan2).sqrt() - 1.0) / 2.0
        };
        for alpha in [0.05f32, 0.3, 0.7, 1.0] {
            for nv in [0.05f32, 0.3, 0.6, 0.99] {
                for nl in [0.1f32, 0.5, 0.9] {
                    let a = alpha as f64;
                    let g2 = 1.0 / (1.0 + lambda(a, nv as f64) + lambda(a, nl as f64));
                    let want = g2 / (4.0 * nl as f64 * nv as f64);
                    let got = pbr(alpha).v(nl, nv) as f64;
                    assert!(
                        (got - want).abs() <= 1e-4 * want,
                        "alpha {alpha}, n.v {nv}, n.l {nl}: V {got} vs {want}"
                    );
                }
            }
        }
    }

    /// Schlick's F = f0 + (f90 - f0)(1 - cos)^5: f0 head-on, f90 at grazing,
    /// and the fifth power between (a fourth power is 2x off at cos 0.5).
    #[test]
    fn schlick_fresnel_at_its_ends_and_between() {
        let f0 = Vec3::new(0.04, 0.5, 0.9);
        assert_eq!(schlick(f0, 1.0, 1.0), f0);
        assert!(
            (schlick(f0, 0.7, 0.0) - Vec3::splat(0.7))
                .abs()
                .max_element()
                < 1e-6
        );
        for cos in [0.1f32, 0.5, 0.8] {
            let want = f0 + (Vec3::ONE - f0) * (1.0 - cos).powi(5);
            let got = schlick(f0, 1.0, cos);
            assert!(
                (got - want).abs().max_element() < 1e-6,
                "cos {cos}: {got} vs {want}"
            );
        }
    }

    /// A white conductor (F = 1), its single-scattering albedo integrated
    /// over the hemisphere by quadrature: nearly 1 when smooth (alpha 0.1:
    /// the microfacet multiple scattering it leaves out is under 3%),
    /// never above 1, and exactly 1 - ln 2 head-on at alpha = 1, where
    /// D = 1/pi and V = 1 / (2 (n.l + n.v)), so the albedo is the integral
    /// of mu / (1 + mu) over mu in [0, 1].
    #[test]
    fn a_white_conductor_conserves_energy() {
        let albedo = |alpha: f32, wo: Vec3| {
            let p = pbr(alpha);
            let (nt, np) = (1200, 240);
            let mut sum = 0f64;
            for i in 0..nt {
                // mu = cos(theta) in (0, 1), midpoints; d omega = d mu d phi.
                let mu = (i as f64 + 0.5) / nt as f64;
                let s = (1.0 - mu * mu).sqrt();
                for j in 0..np {
                    let phi = 2.0 * std::f64::consts::PI * (j as f64 + 0.5) / np as f64;
                    let wi = Vec3::new((s * phi.cos()) as f32, (s * phi.sin()) as f32, mu as f32);
                    sum += p.eval(wo, wi).x as f64 * mu;
                }
            }
            sum * 2.0 * std::f64::consts::PI / (nt * np) as f64
        };
        let up = Vec3::Z;
        let e = albedo(0.1, up);
        assert!((0.97..=1.001).contains(&e), "alpha 0.1: albedo {e}");
        let exact = 1.0 - std::f64::consts::LN_2;
        let e = albedo(1.0, up);
        assert!((e - exact).abs() < 1e-4, "alpha 1: albedo {e} vs 1 - ln 2");
        for alpha in [0.3f32, 0.6, 1.0] {
            for wo in [up, Vec3::new(0.8, 0.0, 0.6)] {
                let e = albedo(alpha, wo);
                assert!(e <= 1.001 && e > 0.25, "alpha {alpha}, wo {wo}: albedo {e}");
            }
        }
    }
}
