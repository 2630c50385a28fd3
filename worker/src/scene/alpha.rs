//! What a ray meets on its way: alpha cutouts (glTF `alphaMode` MASK and
//! BLEND), so that every ray, camera, shadow or photon, meets a surface
//! only where its coverage says (a cut-out card's shadow is the same for
//! the path tracer's shadow rays and for the photons that pass it); and
//! the absorption inside solid glass (`KHR_materials_volume`).

use super::Scene;
use super::material::Alpha;
use crate::geometry::Hit;
use crate::sampling::mix64;
use glam::Vec3;

impl Scene {
    /// The closest surface the ray `o + t d`, t in (0, tmax), meets.
    #[inline]
    pub fn intersect(&self, o: Vec3, d: Vec3, tmax: f32) -> Option<Hit> {
        if !self.cutouts {
            return self.accel.intersect(o, d, tmax);
        }
        self.accel
            .intersect_where(o, d, tmax, |tri, b1, b2| self.present(tri, b1, b2, o, d))
    }

    /// True when no surface lies on the segment `o + t d`, t in (0, tmax).
    #[inline]
    pub fn unoccluded(&self, o: Vec3, d: Vec3, tmax: f32) -> bool {
        if !self.cutouts {
            return self.accel.unoccluded(o, d, tmax);
        }
        self.accel
            .unoccluded_where(o, d, tmax, |tri, b1, b2| self.present(tri, b1, b2, o, d))
    }

    /// Beer–Lambert transmittance exp(-sigma_a t) of the segment that ends
    /// at `hit` travelling along `d`, when it ends on the back (the inside)
    /// of a solid dielectric that absorbs; one otherwise. The medium is the
    /// one of the surface a segment ends on from inside: a closed solid
    /// with nothing inside it, as glass objects are.
    #[inline]
    pub fn transmittance(&self, hit: &Hit, d: Vec3) -> Vec3 {
        if !self.absorbing {
            return Vec3::ONE;
        }
        let m = self.material_of(hit.tri);
        if m.absorption == Vec3::ZERO || d.dot(self.normals[hit.tri as usize]) <= 0.0 {
            return Vec3::ONE;
        }
        (-m.absorption * hit.t).exp()
    }

    /// Whether the ray (o, d) meets triangle `tri` at barycentrics (b1, b2).
    /// BLEND's coin is a hash of the ray and the triangle: a pure function
    /// of what made the ray (seed, iteration, purpose, index), fresh for
    /// every ray, the same however the traversal visits the triangles.
    #[inline]
    fn present(&self, tri: u32, b1: f32, b2: f32, o: Vec3, d: Vec3) -> bool {
        let m = self.material_of(tri);
        match m.alpha {
            Alpha::Opaque => true,
            Alpha::Mask { cutoff } => m.coverage(&self.textures, self.uv_at(tri, b1, b2)) >= cutoff,
            Alpha::Blend => {
                let a = m.coverage(&self.textures, self.uv_at(tri, b1, b2));
                a >= 1.0 || (a > 0.0 && coin(o, d, tri) < a)
            }
        }
    }
}

/// A uniform number in [0, 1) from a ray and a triangle.
#[inline]
fn coin(o: Vec3, d: Vec3, tri: u32) -> f32 {
    let word = |a: f32, b: f32| ((a.to_bits() as u64) << 32) | b.to_bits() as u64;
    let mut h = mix64(word(o.x, o.y) ^ 0x9e37_79b9_7f4a_7c15);
    h = mix64(h ^ word(o.z, d.x));
    h = mix64(h ^ word(d.y, d.z));
    h = mix64(h ^ tri as u64);
    (h >> 40) as f32 * (1.0 / (1u64 << 24) as f32)
}
