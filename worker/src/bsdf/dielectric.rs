//! A smooth dielectric interface: exact unpolarised Fresnel reflection and
//! Snell refraction, or a thin wall that lets the transmitted part through
//! unbent. No tint, no absorption; radiance is not rescaled by eta^2 at the
//! interface (docs/scene-conventions.md's closed glass bodies with camera and
//! lights in air make the factors cancel on every path, and leaving them out
//! keeps photon flux and camera importance symmetric).

use super::{BsdfSample, reflect_z};
use glam::Vec3;

#[derive(Clone, Copy, Debug)]
pub struct Dielectric {
    /// Index of refraction of the inside (back side) relative to the outside.
    pub eta: f32,
    /// Thin-walled: transmission passes straight through.
    pub thin: bool,
}

/// Fresnel reflectance for light arriving at `cos_i` >= 0 onto a medium
/// with relative index `eta` = n_t / n_i (Born & Wolf; pbrt-v4 eq. 9.5).
#[inline]
pub fn fresnel_dielectric(cos_i: f32, eta: f32) -> f32 {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let sin2_t = (1.0 - cos_i * cos_i) / (eta * eta);
    if sin2_t >= 1.0 {
        return 1.0; // total internal reflection
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let r_parl = (eta * cos_i - cos_t) / (eta * cos_i + cos_t);
    let r_perp = (cos_i - eta * cos_t) / (cos_i + eta * cos_t);
    0.5 * (r_parl * r_parl + r_perp * r_perp)
}

impl Dielectric {
    /// Chooses reflection with probability F, so both branches carry weight 1.
    #[inline]
    pub fn sample(&self, wo: Vec3, uc: f32) -> Option<BsdfSample> {
        let cos_o = wo.z;
        if cos_o == 0.0 {
            return None;
        }
        let eta_rel = if cos_o > 0.0 {
            self.eta
        } else {
            1.0 / self.eta
        };
        let f = fresnel_dielectric(cos_o.abs(), eta_rel);
        let wi = if uc < f {
            reflect_z(wo)
        } else if self.thin {
            -wo
        } else {
            // Snell: wi = -wo / eta + (cos_o / eta - cos_t) n, n on wo's side.
            let sin2_t = (1.0 - cos_o * cos_o) / (eta_rel * eta_rel);
            let cos_t = (1.0 - sin2_t).max(0.0).sqrt();
            let n = Vec3::Z * cos_o.signum();
            (-wo / eta_rel + (cos_o.abs() / eta_rel - cos_t) * n).normalize()
        };
        Some(BsdfSample {
            wi,
            weight: Vec3::ONE,
            pdf: 1.0,
            delta: true,
        })
    }
}
