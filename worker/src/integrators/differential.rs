//! Camera ray differentials (Igehy 1999, "Tracing ray differentials";
//! pbrt-v4 section 10.1): two auxiliary rays, one region (pixel or PPM
//! stratum) to the right and one below, carried with the camera path
//! through mirrors and glass, so that at the visible point they span the
//! pixel's footprint on the surface. SPPM takes its initial radius from
//! that footprint (docs/design.md, "The initial radius").
//!
//! The auxiliary rays are traced exactly against the tangent plane of each
//! hit and scattered with the hit's own normal: the meshes are flat-shaded,
//! so that is exact for a facet, where pbrt's first-order derivatives
//! would be too. A glossy or diffuse bounce, a ray parallel to the plane,
//! or an auxiliary ray totally reflected where the camera ray refracts
//! loses the footprint (`None`).

use crate::bsdf::Bsdf;
use glam::Vec3;

/// The two auxiliary rays (origin, unit direction) of a camera ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Differential {
    pub x: (Vec3, Vec3),
    pub y: (Vec3, Vec3),
}

/// Where an auxiliary ray `(o, d)` meets the plane through `p` with normal
/// `n`; `None` if it runs (nearly) parallel to the plane.
#[inline]
fn on_plane((o, d): (Vec3, Vec3), p: Vec3, n: Vec3) -> Option<Vec3> {
    let dn = d.dot(n);
    if dn.abs() < 1e-6 {
        return None;
    }
    let t = (p - o).dot(n) / dn;
    let q = o + t * d;
    q.is_finite().then_some(q)
}

/// `d` reflected about the plane of normal `n` (either side).
#[inline]
fn reflect(d: Vec3, n: Vec3) -> Vec3 {
    d - 2.0 * d.dot(n) * n
}

/// `d` refracted into the plane of normal `n` (the front side's), with
/// `eta` the back side's index over the front's, as `Dielectric` samples
/// it; `None` past the critical angle, or if `d` arrives from the other
/// side than `front` says.
#[inline]
fn refract(d: Vec3, n: Vec3, eta: f32, front: bool) -> Option<Vec3> {
    let wo = -d;
    let cos_o = wo.dot(n);
    if (cos_o > 0.0) != front || cos_o == 0.0 {
        return None;
    }
    let eta_rel = if front { eta } else { 1.0 / eta };
    let sin2_t = (1.0 - cos_o * cos_o) / (eta_rel * eta_rel);
    if sin2_t >= 1.0 {
        return None;
    }
    let cos_t = (1.0 - sin2_t).sqrt();
    let side = n * cos_o.signum();
    Some((-wo / eta_rel + (cos_o.abs() / eta_rel - cos_t) * side).normalize())
}

impl Differential {
    /// The auxiliary rays moved onto the plane of a hit at `p` with
    /// geometric normal `ng`, and the footprint's two edges there
    /// (dp/dx, dp/dy), or `None` if either ray misses the plane.
    pub fn at_hit(&mut self, p: Vec3, ng: Vec3) -> Option<(Vec3, Vec3)> {
        let px = on_plane(self.x, p, ng)?;
        let py = on_plane(self.y, p, ng)?;
        self.x.0 = px;
        self.y.0 = py;
        Some((px - p, py - p))
    }

    /// The auxiliary rays scattered as the camera ray was, from direction
    /// `d` into `wi`, by the delta BSDF `bsdf` of front normal `ng`;
    /// `None` for any other BSDF, or where an auxiliary ray cannot follow
    /// (it would be totally reflected).
    pub fn scatter(&mut self, bsdf: &Bsdf, ng: Vec3, d: Vec3, wi: Vec3) -> Option<()> {
        let reflected = (wi.dot(ng) > 0.0) == (d.dot(ng) < 0.0);
        let front = d.dot(ng) < 0.0;
        let turn = |a: Vec3| -> Option<Vec3> {
            match bsdf {
                Bsdf::Mirror(_) => Some(reflect(a, ng)),
                Bsdf::Dielectric(_) if reflected => Some(reflect(a, ng)),
                Bsdf::Dielectric(g) if g.thin => Some(a),
                Bsdf::Dielectric(g) => refract(a, ng, g.eta, front),
                _ => None,
            }
        };
        let dx = turn(self.x.1)?;
        let dy = turn(self.y.1)?;
        self.x.1 = dx;
        self.y.1 = dy;
        Some(())
    }
}

/// The radius of the disk whose area is the parallelogram of `dpdx` and
/// `dpdy`: a footprint's size regardless of its shape.
#[inline]
pub fn footprint_radius(dpdx: Vec3, dpdy: Vec3) -> f32 {
    (dpdx.cross(dpdy).length() * std::f32::consts::FRAC_1_PI).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::bsdf::{Dielectric, Lambert, Mirror};

    /// Rays from the origin down -z, one unit apart at distance 1 in x and y.
    fn pinhole(spread: f32) -> (Vec3, Differential) {
        let d = Vec3::NEG_Z;
        let diff = Differential {
            x: (Vec3::ZERO, Vec3::new(spread, 0.0, -1.0).normalize()),
            y: (Vec3::ZERO, Vec3::new(0.0, spread, -1.0).normalize()),
        };
        (d, diff)
    }

    #[test]
    fn a_footprint_grows_with_distance_and_with_obliquity() {
        // Facing plane at distance 2: edges 2 * spread, area 4 spread^2.
        let (_, mut a) = pinhole(0.01);
        let (dx, dy) = a.at_hit(Vec3::new(0.0, 0.0, -2.0), Vec3::Z).unwrap();
        let r = footprint_radius(dx, dy);
        let want = (4.0e-4 / std::f32::consts::PI).sqrt();
        assert!((r - want).abs() < 1e-3 * want, "{r} {want}");
        // The same plane tilted by 60 degrees about y: the x edge stretches
        // by 1 / cos 60 = 2, so the area doubles.
        // (A finite difference: with a spread of 0.01 the ratio would be
        // 1.43, the far edge reaching further down the slope.)
        let (_, mut a) = pinhole(0.001);
        let (dx, dy) = a.at_hit(Vec3::new(0.0, 0.0, -2.0), Vec3::Z).unwrap();
        let r = footprint_radius(dx, dy);
        let (_, mut b) = pinhole(0.001);
        let n = Vec3::new(60f32.to_radians().sin(), 0.0, 60f32.to_radians().cos());
        let (dx, dy) = b.at_hit(Vec3::new(0.0, 0.0, -2.0), n).unwrap();
        let tilted = footprint_radius(dx, dy);
        assert!((tilted / r - 2f32.sqrt()).abs() < 0.01, "{}", tilted / r);
        // Parallel to the plane: no footprint.
        let (_, mut c) = pinhole(0.0);
        assert_eq!(c.at_hit(Vec3::new(0.0, -1.0, 0.0), Vec3::Y), None);
    }

    #[test]
    fn a_flat_mirror_keeps_the_spread_of_the_path_length() {
        // A mirror at distance 1 facing the camera, then a wall 1 behind the
        // camera: the footprint is that of a plane at distance 2 seen
        // directly.
        let (d, mut a) = pinhole(0.01);
        a.at_hit(Vec3::new(0.0, 0.0, -1.0), Vec3::Z).unwrap();
        let wi = reflect(d, Vec3::Z);
        a.scatter(&Bsdf::Mirror(Mirror { color: Vec3::ONE }), Vec3::Z, d, wi)
            .unwrap();
        let (dx, dy) = a.at_hit(Vec3::new(0.0, 0.0, 0.0), Vec3::NEG_Z).unwrap();
        let (_, mut direct) = pinhole(0.01);
        let (ex, ey) = direct.at_hit(Vec3::new(0.0, 0.0, -2.0), Vec3::Z).unwrap();
        let (r, want) = (footprint_radius(dx, dy), footprint_radius(ex, ey));
        assert!((r - want).abs() < 1e-4 * want, "{r} {want}");
    }

    #[test]
    fn a_glass_slab_narrows_the_spread_inside_and_restores_it_outside() {
        let glass = Bsdf::Dielectric(Dielectric {
            eta: 1.5,
            thin: false,
        });
        // Into the slab's top face at z = -1 (front normal +z).
        let (d, mut a) = pinhole(0.01);
        a.at_hit(Vec3::new(0.0, 0.0, -1.0), Vec3::Z).unwrap();
        a.scatter(&glass, Vec3::Z, d, d).unwrap();
        // Snell at small angles: the spread inside is 1/1.5 of outside.
        let inside = a.x.1.x / -a.x.1.z;
        assert!((inside - 0.01 / 1.5).abs() < 1e-5, "{inside}");
        // Out of the bottom face at z = -2 (front normal -z, outward).
        a.at_hit(Vec3::new(0.0, 0.0, -2.0), Vec3::NEG_Z).unwrap();
        a.scatter(&glass, Vec3::NEG_Z, d, d).unwrap();
        let out = a.x.1.x / -a.x.1.z;
        assert!((out - 0.01).abs() < 1e-5, "{out}");
        // At z = -3, the edge is 0.01 + 0.01 / 1.5 + 0.01, not 0.03.
        let (dx, _) = a.at_hit(Vec3::new(0.0, 0.0, -3.0), Vec3::Z).unwrap();
        assert!((dx.x - (0.02 + 0.01 / 1.5)).abs() < 1e-5, "{}", dx.x);
        // Reflection off the glass is a mirror's.
        let (d, mut b) = pinhole(0.01);
        b.at_hit(Vec3::new(0.0, 0.0, -1.0), Vec3::Z).unwrap();
        b.scatter(&glass, Vec3::Z, d, reflect(d, Vec3::Z)).unwrap();
        assert!((b.x.1 - reflect(pinhole(0.01).1.x.1, Vec3::Z)).length() < 1e-6);
    }

    #[test]
    fn an_auxiliary_ray_past_the_critical_angle_loses_the_footprint() {
        let glass = Bsdf::Dielectric(Dielectric {
            eta: 1.5,
            thin: false,
        });
        // Leaving the glass (arriving on the back side) just below the
        // critical angle asin(1 / 1.5) = 41.8 degrees; the auxiliary ray
        // 1 degree steeper is past it.
        let at = |deg: f32| {
            let t = deg.to_radians();
            Vec3::new(t.sin(), 0.0, t.cos())
        };
        let d = at(41.0);
        let mut a = Differential {
            x: (Vec3::ZERO, at(42.0)),
            y: (Vec3::ZERO, at(41.0)),
        };
        a.at_hit(Vec3::Z, Vec3::Z).unwrap();
        let wi = refract(d, Vec3::Z, 1.5, false).unwrap();
        assert_eq!(a.scatter(&glass, Vec3::Z, d, wi), None);
        // A diffuse bounce has no footprint to carry.
        let lambert = Bsdf::Lambert(Lambert {
            albedo: Vec3::splat(0.5),
        });
        let (d, mut b) = pinhole(0.01);
        assert_eq!(b.scatter(&lambert, Vec3::Z, d, Vec3::Z), None);
    }
}
