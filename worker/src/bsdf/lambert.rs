//! The Lambertian BRDF: f = albedo / pi on the front side.

use super::BsdfSample;
use crate::sampling::cosine_hemisphere;
use glam::{Vec2, Vec3};
use std::f32::consts::FRAC_1_PI;

#[derive(Clone, Copy, Debug)]
pub struct Lambert {
    pub albedo: Vec3,
}

impl Lambert {
    #[inline]
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        if wo.z > 0.0 && wi.z > 0.0 {
            self.albedo * FRAC_1_PI
        } else {
            Vec3::ZERO
        }
    }

    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        if wo.z > 0.0 && wi.z > 0.0 {
            wi.z * FRAC_1_PI
        } else {
            0.0
        }
    }

    /// Cosine-weighted: the weight f cos / pdf is the albedo itself.
    #[inline]
    pub fn sample(&self, wo: Vec3, u: Vec2) -> Option<BsdfSample> {
        if wo.z <= 0.0 {
            return None;
        }
        let wi = cosine_hemisphere(u);
        let pdf = wi.z * FRAC_1_PI;
        (pdf > 0.0).then_some(BsdfSample {
            wi,
            weight: self.albedo,
            pdf,
            delta: false,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// albedo / pi for every pair of directions above the surface, zero
    /// below it; the pdf is cos / pi; a sample's weight is the albedo.
    #[test]
    fn lambert_is_albedo_over_pi() {
        let l = Lambert {
            albedo: Vec3::new(0.2, 0.5, 0.9),
        };
        let up = |x: f32, y: f32| Vec3::new(x, y, (1.0 - x * x - y * y).sqrt());
        for (wo, wi) in [(up(0.0, 0.0), up(0.3, 0.4)), (up(0.9, 0.1), up(-0.6, 0.7))] {
            assert_eq!(l.eval(wo, wi), l.albedo / std::f32::consts::PI);
            assert!((l.pdf(wo, wi) - wi.z / std::f32::consts::PI).abs() < 1e-7);
            assert_eq!(l.eval(wo, -wi), Vec3::ZERO);
            assert_eq!(l.eval(-wo, wi), Vec3::ZERO);
        }
        let s = l.sample(up(0.1, 0.2), Vec2::new(0.3, 0.7)).unwrap();
        assert_eq!(s.weight, l.albedo);
        assert!(s.wi.z > 0.0 && !s.delta);
    }
}
