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
