//! Ray casting against the scene's triangles: an obvhs CWBVH (8-wide,
//! compressed) for closest hits and occlusion, and the robust ray offsets
//! that keep a ray from hitting the surface it leaves.

use glam::{Vec3, Vec3A};
use obvhs::{
    BvhBuildParams,
    cwbvh::{CwBvh, builder::build_cwbvh_from_tris},
    ray::{Ray, RayHit},
    rt_triangle::RtTriangle,
    triangle::Triangle,
};

/// The closest intersection along a ray.
#[derive(Clone, Copy, Debug)]
pub struct Hit {
    pub t: f32,
    /// Index of the triangle in the scene's triangle array.
    pub tri: u32,
    /// Barycentrics of vertices 1 and 2 (vertex 0 has 1 - b1 - b2).
    pub b1: f32,
    pub b2: f32,
}

/// Triangles in BVH order plus the map back to scene order.
///
/// The BVH lives in a frame scaled by a power of two (exact in floating
/// point) so that the scene's diagonal is about 1024: obvhs clamps a node's
/// entry distance to an absolute 1e-4, which would drop every hit closer
/// than that in a millimetre-sized scene and blur hits in a 1 m one.
pub struct Accel {
    bvh: CwBvh,
    /// 2^k: world to BVH frame, and back.
    scale: f32,
    inv_scale: f32,
    /// `rt[i]` is the triangle at BVH primitive slot `i`.
    rt: Vec<RtTriangle>,
    /// Scene triangle index of BVH slot `i`.
    slot_tri: Vec<u32>,
}

impl Accel {
    /// The bytes it holds, about (what a cache of scenes counts).
    pub fn approx_bytes(&self) -> usize {
        use std::mem::size_of_val;
        size_of_val(&self.bvh.nodes[..])
            + size_of_val(&self.bvh.primitive_indices[..])
            + self
                .bvh
                .exact_node_aabbs
                .as_ref()
                .map_or(0, |a| size_of_val(&a[..]))
            + size_of_val(&self.rt[..])
            + size_of_val(&self.slot_tri[..])
    }

    /// Builds the BVH over world-space triangles `[p0, p1, p2]`.
    pub fn build(tris: &[[Vec3; 3]]) -> Self {
        if tris.is_empty() {
            return Accel {
                bvh: CwBvh::default(),
                scale: 1.0,
                inv_scale: 1.0,
                rt: Vec::new(),
                slot_tri: Vec::new(),
            };
        }
        let (mut lo, mut hi) = (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY));
        for t in tris {
            for p in t {
                lo = lo.min(*p);
                hi = hi.max(*p);
            }
        }
        let diag = (hi - lo).length().max(f32::MIN_POSITIVE);
        let k = (1024.0 / diag).log2().round().clamp(-100.0, 100.0) as i32;
        let scale = 2f32.powi(k);
        let obvhs_tris: Vec<Triangle> = tris
            .iter()
            .map(|t| Triangle {
                v0: (t[0] * scale).into(),
                v1: (t[1] * scale).into(),
                v2: (t[2] * scale).into(),
            })
            .collect();
        let mut build_time = std::time::Duration::ZERO;
        let bvh =
            build_cwbvh_from_tris(&obvhs_tris, BvhBuildParams::medium_build(), &mut build_time);
        // Lay the triangles out in traversal order so a leaf's triangles sit
        // together in memory (and spatial splits may list one twice).
        let slot_tri = bvh.primitive_indices.clone();
        let rt = slot_tri
            .iter()
            .map(|&i| RtTriangle::from(&obvhs_tris[i as usize]))
            .collect();
        Accel {
            bvh,
            scale,
            inv_scale: 1.0 / scale,
            rt,
            slot_tri,
        }
    }

    /// The closest hit with t in (0, tmax), if any.
    #[inline]
    pub fn intersect(&self, origin: Vec3, dir: Vec3, tmax: f32) -> Option<Hit> {
        if self.rt.is_empty() {
            return None;
        }
        let ray = make_ray(origin * self.scale, dir, tmax * self.scale);
        let mut hit = RayHit::none();
        if !self
            .bvh
            .ray_traverse(ray, &mut hit, |r, id| self.rt[id].intersect(r))
        {
            return None;
        }
        Some(self.hit_of(&ray, &hit))
    }

    /// True when nothing lies on the segment `origin + t dir`, t in (0, tmax).
    #[inline]
    pub fn unoccluded(&self, origin: Vec3, dir: Vec3, tmax: f32) -> bool {
        if self.rt.is_empty() {
            return true;
        }
        let ray = make_ray(origin * self.scale, dir, tmax * self.scale);
        self.bvh
            .ray_traverse_miss(ray, |r, id| self.rt[id].intersect(r))
    }

    /// [`Accel::intersect`] counting only the hits `keep(triangle, b1, b2)`
    /// accepts (alpha cutouts): the traversal goes on past a refused one.
    #[inline]
    pub fn intersect_where(
        &self,
        origin: Vec3,
        dir: Vec3,
        tmax: f32,
        keep: impl Fn(u32, f32, f32) -> bool,
    ) -> Option<Hit> {
        if self.rt.is_empty() {
            return None;
        }
        let ray = make_ray(origin * self.scale, dir, tmax * self.scale);
        let mut hit = RayHit::none();
        if !self
            .bvh
            .ray_traverse(ray, &mut hit, |r, id| self.kept(r, id, &keep))
        {
            return None;
        }
        Some(self.hit_of(&ray, &hit))
    }

    /// [`Accel::unoccluded`] where only the hits `keep` accepts block.
    #[inline]
    pub fn unoccluded_where(
        &self,
        origin: Vec3,
        dir: Vec3,
        tmax: f32,
        keep: impl Fn(u32, f32, f32) -> bool,
    ) -> bool {
        if self.rt.is_empty() {
            return true;
        }
        let ray = make_ray(origin * self.scale, dir, tmax * self.scale);
        self.bvh
            .ray_traverse_miss(ray, |r, id| self.kept(r, id, &keep))
    }

    /// The scene's [`Hit`] for obvhs's closest hit of `ray`.
    #[inline]
    fn hit_of(&self, ray: &Ray, hit: &RayHit) -> Hit {
        let slot = hit.primitive_id as usize;
        let (b1, b2) = barycentrics(&self.rt[slot], ray.origin, ray.direction);
        Hit {
            t: hit.t * self.inv_scale,
            tri: self.slot_tri[slot],
            b1,
            b2,
        }
    }

    /// Slot `id`'s hit distance, or infinity (no hit) when `keep` refuses it.
    #[inline]
    fn kept(&self, r: &Ray, id: usize, keep: &impl Fn(u32, f32, f32) -> bool) -> f32 {
        let t = self.rt[id].intersect(r);
        if t < r.tmax {
            let (b1, b2) = barycentrics(&self.rt[id], r.origin, r.direction);
            if !keep(self.slot_tri[id], b1, b2) {
                return f32::INFINITY;
            }
        }
        t
    }
}

/// An obvhs ray. Negative zeros in the direction are made positive: obvhs
/// takes the octant from the sign bits and the slab inverse from `signum`,
/// which disagree on -0.0 and make axis-aligned rays miss flat boxes.
#[inline(always)]
fn make_ray(origin: Vec3, dir: Vec3, tmax: f32) -> Ray {
    let d = Vec3A::from(dir) + Vec3A::ZERO;
    Ray::new(origin.into(), d, 0.0, tmax.min(f32::MAX))
}

/// Möller–Trumbore barycentrics of the ray's hit on `t` (v0 + e2 = p2, v0 - e1 = p1).
#[inline]
fn barycentrics(t: &RtTriangle, o: Vec3A, d: Vec3A) -> (f32, f32) {
    let e1 = -t.e1; // p1 - p0
    let e2 = t.e2; // p2 - p0
    let pvec = d.cross(e2);
    let det = e1.dot(pvec);
    if det == 0.0 {
        return (0.0, 0.0);
    }
    let inv = 1.0 / det;
    let tvec = o - t.v0;
    let b1 = (tvec.dot(pvec) * inv).clamp(0.0, 1.0);
    let b2 = (d.dot(tvec.cross(e1)) * inv).clamp(0.0, 1.0 - b1);
    (b1, b2)
}

/// How far to push a ray's origin off a surface at `p` on triangle `tri`:
/// a few thousand ulps of the largest coordinate involved, so the offset
/// scales with the scene (1e-3 m or 1e4 m alike) and exceeds the rounding
/// error of both the hit point and the next intersection test.
#[inline]
pub fn offset_scale(p: Vec3, tri: &[Vec3; 3]) -> f32 {
    let m = p
        .abs()
        .max(tri[0].abs())
        .max(tri[1].abs())
        .max(tri[2].abs())
        .max_element();
    m * (1.0 / (1u32 << 17) as f32) + f32::MIN_POSITIVE
}

/// `p` moved off the surface with geometric normal `ng`, to the side `w` points to.
#[inline]
pub fn offset_origin(p: Vec3, ng: Vec3, w: Vec3, scale: f32) -> Vec3 {
    if w.dot(ng) >= 0.0 {
        p + ng * scale
    } else {
        p - ng * scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad(scale: f32) -> Vec<[Vec3; 3]> {
        let s = scale;
        vec![
            [
                Vec3::new(-s, 0.0, -s),
                Vec3::new(-s, 0.0, s),
                Vec3::new(s, 0.0, s),
            ],
            [
                Vec3::new(-s, 0.0, -s),
                Vec3::new(s, 0.0, s),
                Vec3::new(s, 0.0, -s),
            ],
        ]
    }

    #[test]
    fn closest_hit_and_barycentrics() {
        let accel = Accel::build(&quad(1.0));
        let hit = accel
            .intersect(Vec3::new(0.2, 1.0, 0.3), -Vec3::Y, f32::INFINITY)
            .unwrap();
        assert!((hit.t - 1.0).abs() < 1e-6);
        let tris = quad(1.0);
        let t = tris[hit.tri as usize];
        let p = t[0] * (1.0 - hit.b1 - hit.b2) + t[1] * hit.b1 + t[2] * hit.b2;
        assert!((p - Vec3::new(0.2, 0.0, 0.3)).length() < 1e-6);
        assert!(
            accel
                .intersect(Vec3::new(0.2, 1.0, 0.3), Vec3::Y, f32::INFINITY)
                .is_none()
        );
        // Axis-aligned, with negative zeros, onto an axis-aligned flat box.
        let down = Vec3::new(-0.0, -1.0, -0.0);
        assert!(
            accel
                .intersect(Vec3::new(-0.2, 1.0, 0.3), down, f32::INFINITY)
                .is_some()
        );
        assert!(!accel.unoccluded(Vec3::new(0.2, 1.0, 0.3), -Vec3::Y, 2.0));
        assert!(accel.unoccluded(Vec3::new(0.2, 1.0, 0.3), -Vec3::Y, 0.5));
    }

    /// The same rays find the same triangles in a scene scaled by 1e-3 or
    /// 1e4 (an icosphere's small triangles near the ray origins included).
    #[test]
    fn hits_do_not_depend_on_the_scene_scale() {
        use crate::sampling::{Purpose, Stream, uniform_sphere};
        // A box of quads around a fan of thin slivers near the origin.
        let mut tris = Vec::new();
        for i in 0..200 {
            let a = i as f32 * 0.0314;
            let (s, c) = a.sin_cos();
            tris.push([
                Vec3::new(0.0, -0.01, 0.0),
                Vec3::new(0.05 * c, 0.0, 0.05 * s),
                Vec3::new(0.05 * c, 0.01, 0.05 * s),
            ]);
        }
        for z in [-1.0f32, 1.0] {
            tris.extend(quad(1.0).iter().map(|t| t.map(|p| Vec3::new(p.x, p.z, z))));
        }
        let base = Accel::build(&tris);
        let mut rng = Stream::new(4, Purpose::Photon, 1, 2);
        for scale in [1e-3f32, 1e4] {
            let scaled: Vec<[Vec3; 3]> = tris.iter().map(|t| t.map(|p| p * scale)).collect();
            let accel = Accel::build(&scaled);
            let mut found = 0;
            for _ in 0..20_000 {
                let o = Vec3::new(
                    rng.next_f32() - 0.5,
                    rng.next_f32() - 0.5,
                    rng.next_f32() - 0.5,
                ) * 0.2;
                let d = uniform_sphere(rng.next_2d());
                let a = base.intersect(o, d, f32::INFINITY).map(|h| h.tri);
                let b = accel.intersect(o * scale, d, f32::INFINITY).map(|h| h.tri);
                assert_eq!(a, b, "scale {scale}: origin {o}, direction {d}");
                found += a.is_some() as u32;
            }
            assert!(found > 1000);
        }
    }

    /// A ray leaving a surface never hits it again, at any scene scale and
    /// for grazing directions.
    #[test]
    fn offsets_prevent_self_hits_at_every_scale() {
        for scale in [1e-3f32, 1.0, 1e4] {
            let tris = quad(scale);
            let accel = Accel::build(&tris);
            for i in 0..200 {
                let f = i as f32 / 200.0;
                let p = Vec3::new((f - 0.5) * scale * 1.9, 0.0, (0.37 - f) * scale * 1.2);
                let ng = Vec3::Y;
                let grazing = 1e-3 + f * 0.5;
                let w = Vec3::new(1.0, grazing, 0.3).normalize();
                let tri = &tris[if p.x > p.z { 1 } else { 0 }];
                let o = offset_origin(p, ng, w, offset_scale(p, tri));
                assert!(
                    accel.intersect(o, w, f32::INFINITY).is_none(),
                    "self hit at scale {scale}, sample {i}"
                );
                // The same point is hit from above, so the test can fail.
                let above = p + Vec3::new(0.0, scale, 0.0);
                let h = accel.intersect(above, -Vec3::Y, f32::INFINITY).unwrap();
                assert!((h.t - scale).abs() <= 1e-5 * scale);
            }
        }
    }
}
