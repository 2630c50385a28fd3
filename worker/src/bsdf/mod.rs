//! Scattering functions of the materials of docs/scene-conventions.md, in the local
//! shading frame (z = normal).
//!
//! Conventions (pbrt's): `wo` points back along the path (towards the camera
//! for camera paths, towards the previous vertex for photons), `wi` is the
//! sampled direction, both unit vectors leaving the surface. `eval` returns
//! f(wo, wi) without the cosine; a sample's `weight` is f |cos(wi)| / pdf.
//! Opaque BSDFs expect `wo.z > 0` (the caller flips the frame to the side
//! the path arrives from); the dielectric uses the geometric front side as
//! +z and works from either side.

mod dielectric;
mod lambert;
mod pbr;

#[cfg(test)]
mod tests;

pub use dielectric::{Dielectric, fresnel_dielectric};
pub use lambert::Lambert;
pub use pbr::{MIN_ALPHA, Pbr};

use glam::{Vec2, Vec3};

/// GGX alpha below which a mostly metallic surface counts as glossy.
pub const GLOSSY_ALPHA: f32 = 0.09;

/// One sampled direction.
#[derive(Clone, Copy, Debug)]
pub struct BsdfSample {
    pub wi: Vec3,
    /// f(wo, wi) |cos theta_i| / pdf.
    pub weight: Vec3,
    /// Solid-angle density (meaningless when `delta`).
    pub pdf: f32,
    /// The direction came from a Dirac delta lobe (mirror, glass).
    pub delta: bool,
}

/// A perfect mirror with constant reflectance `color` (no Fresnel).
#[derive(Clone, Copy, Debug)]
pub struct Mirror {
    pub color: Vec3,
}

/// The BSDF at one surface point.
#[derive(Clone, Copy, Debug)]
pub enum Bsdf {
    Lambert(Lambert),
    Mirror(Mirror),
    Dielectric(Dielectric),
    Pbr(Pbr),
}

/// Ideal reflection about +z.
#[inline]
pub fn reflect_z(w: Vec3) -> Vec3 {
    Vec3::new(-w.x, -w.y, w.z)
}

impl Bsdf {
    /// True when every direction it scatters into comes from a delta lobe,
    /// so next-event estimation and density estimation are useless there.
    #[inline]
    pub fn is_delta(&self) -> bool {
        matches!(self, Bsdf::Mirror(_) | Bsdf::Dielectric(_))
    }

    /// A narrow lobe that density estimation would blur: a smooth metal.
    /// Photon mappers look through it, like through a delta, rather than
    /// storing a visible point or a photon on it (pbrt-v4 does the same).
    #[inline]
    pub fn is_glossy(&self) -> bool {
        matches!(self, Bsdf::Pbr(p) if p.metallic > 0.5 && p.alpha < GLOSSY_ALPHA)
    }

    /// Whether the frame must keep the geometric front side as +z (the
    /// dielectric), instead of being flipped towards `wo`.
    #[inline]
    pub fn two_sided_interface(&self) -> bool {
        matches!(self, Bsdf::Dielectric(_))
    }

    #[inline]
    pub fn eval(&self, wo: Vec3, wi: Vec3) -> Vec3 {
        match self {
            Bsdf::Lambert(b) => b.eval(wo, wi),
            Bsdf::Pbr(b) => b.eval(wo, wi),
            Bsdf::Mirror(_) | Bsdf::Dielectric(_) => Vec3::ZERO,
        }
    }

    #[inline]
    pub fn pdf(&self, wo: Vec3, wi: Vec3) -> f32 {
        match self {
            Bsdf::Lambert(b) => b.pdf(wo, wi),
            Bsdf::Pbr(b) => b.pdf(wo, wi),
            Bsdf::Mirror(_) | Bsdf::Dielectric(_) => 0.0,
        }
    }

    /// Samples `wi` from two uniform numbers `u` and a third `uc` (the lobe choice).
    #[inline]
    pub fn sample(&self, wo: Vec3, u: Vec2, uc: f32) -> Option<BsdfSample> {
        match self {
            Bsdf::Lambert(b) => b.sample(wo, u),
            Bsdf::Pbr(b) => b.sample(wo, u, uc),
            Bsdf::Dielectric(b) => b.sample(wo, uc),
            Bsdf::Mirror(m) => (wo.z > 0.0).then(|| BsdfSample {
                wi: reflect_z(wo),
                weight: m.color,
                pdf: 1.0,
                delta: true,
            }),
        }
    }
}
