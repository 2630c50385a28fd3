//! Final gathering (Jensen 2001, sec. 9.3): the light reflected diffusely
//! at least once before it reaches a visible point is gathered by rays over
//! its hemisphere, each querying the global map where it first meets a
//! diffuse surface (after any specular bounces). Emission seen by a gather
//! ray is left out (direct light is next-event estimation's), and so is
//! light that reaches the first diffuse surface through specular bounces
//! alone (the caustic map's).
//!
//! The hemisphere is stratified as Ward & Heckbert (1992) do for the
//! irradiance cache: M strata in sin^2(theta) (uniform in projected solid
//! angle) times N in phi, one jittered ray each, so one set of samples
//! serves the plain estimate and the cache's gradients alike.

use super::{Maps, PmSettings};
use crate::geometry::offset_origin;
use crate::integrators::shading_normal;
use crate::integrators::visible::VisiblePoint;
use crate::sampling::{Frame, Stream};
use crate::scene::Scene;
use glam::Vec3;
use std::f32::consts::PI;

/// Specular bounces a gather ray follows before it gives up.
const MAX_SPECULAR_BOUNCES: u32 = 16;

/// M (strata in theta) and N (in phi) for about `rays` rays, N ~ pi M.
pub fn strata(rays: u32) -> (u32, u32) {
    let m = ((rays as f32 / PI).sqrt().round() as u32).max(1);
    let n = ((rays as f32 / m as f32).round() as u32).max(1);
    (m, n)
}

/// The jittered direction of stratum (j, k) in the local frame.
#[inline]
pub fn stratum_dir(j: u32, k: u32, m: u32, n: u32, u: glam::Vec2) -> Vec3 {
    let sin2 = (j as f32 + u.x) / m as f32;
    let (sin, cos) = (sin2.sqrt(), (1.0 - sin2).max(0.0).sqrt());
    let phi = 2.0 * PI * (k as f32 + u.y) / n as f32;
    Vec3::new(sin * phi.cos(), sin * phi.sin(), cos)
}

/// The samples of one hemisphere: radiance and hit distance per stratum,
/// row-major in (j, k).
pub struct Hemisphere {
    pub m: u32,
    pub n: u32,
    pub l: Vec<Vec3>,
    /// Distance to the first surface hit; infinite for rays that escape.
    pub dist: Vec<f32>,
    /// Directions in the local frame of the point's shading normal.
    pub dirs: Vec<Vec3>,
}

/// Radiance reflected diffusely at least once arriving at `vp` from `wi`
/// (world), and the distance to the first surface along `wi`.
pub fn gather_ray(
    scene: &Scene,
    maps: &Maps,
    s: &PmSettings,
    vp: &VisiblePoint,
    wi: Vec3,
    rng: &mut Stream,
) -> (Vec3, f32) {
    // Below the geometric surface though above the shading normal's
    // horizon: nothing arrives from there (`leaves_as_sampled`).
    if !crate::integrators::leaves_as_sampled(vp.ng, vp.n, vp.wo, wi) {
        return (Vec3::ZERO, f32::INFINITY);
    }
    let mut o = offset_origin(vp.p, vp.ng, wi, vp.offset);
    let mut d = wi;
    let mut beta = Vec3::ONE;
    let mut first = f32::INFINITY;
    for bounce in 0..=MAX_SPECULAR_BOUNCES {
        let Some(hit) = scene.intersect(o, d, f32::INFINITY) else {
            break;
        };
        if bounce == 0 {
            first = hit.t;
        }
        beta *= scene.transmittance(&hit, d);
        let sp = scene.surface(&hit);
        let mat = scene.material_of(hit.tri);
        let bsdf = mat.bsdf(&scene.textures, sp.uv);
        let Some(n) = shading_normal(&bsdf, &sp, -d, mat.double_sided) else {
            break;
        };
        if !(bsdf.is_delta() || bsdf.is_glossy()) {
            let q = super::map::Query {
                p: sp.p,
                n,
                shaded: !scene.tri_ns.is_empty(),
                wo: -d,
                bsdf: &bsdf,
            };
            let l = maps
                .global
                .radiance(&q, s.k as usize, s.max_radius * s.max_radius);
            return (beta * l, first);
        }
        // Through the specular surface, as its BSDF says.
        let frame = Frame::new(n);
        let (u_lobe, u_dir) = (rng.next_f32(), rng.next_2d());
        let Some(bs) = bsdf.sample(frame.to_local(-d), u_dir, u_lobe) else {
            break;
        };
        let w = frame.to_world(bs.wi);
        if !crate::integrators::leaves_as_sampled(sp.ng, n, -d, w) {
            break;
        }
        beta *= bs.weight;
        o = offset_origin(sp.p, sp.ng, w, sp.offset);
        d = w;
    }
    (Vec3::ZERO, first)
}

/// Gathers `s.final_gather` stratified rays over `vp`'s hemisphere.
pub fn hemisphere(
    scene: &Scene,
    maps: &Maps,
    s: &PmSettings,
    vp: &VisiblePoint,
    rng: &mut Stream,
) -> Hemisphere {
    let (m, n) = strata(s.final_gather);
    let frame = Frame::new(vp.n);
    let count = (m * n) as usize;
    let mut h = Hemisphere {
        m,
        n,
        l: Vec::with_capacity(count),
        dist: Vec::with_capacity(count),
        dirs: Vec::with_capacity(count),
    };
    for j in 0..m {
        for k in 0..n {
            let dir = stratum_dir(j, k, m, n, rng.next_2d());
            let (l, dist) = gather_ray(scene, maps, s, vp, frame.to_world(dir), rng);
            let l = if l.is_finite() { l } else { Vec3::ZERO };
            h.l.push(l);
            h.dist.push(dist);
            h.dirs.push(dir);
        }
    }
    h
}

/// Indirect diffuse radiance leaving `vp` towards its camera path by final
/// gathering: (pi / MN) sum f(wo, wi) L_i, since the strata are uniform in
/// projected solid angle (pdf cos / pi).
pub fn final_gather(
    scene: &Scene,
    maps: &Maps,
    s: &PmSettings,
    vp: &VisiblePoint,
    rng: &mut Stream,
) -> Vec3 {
    let h = hemisphere(scene, maps, s, vp, rng);
    let wo = Frame::new(vp.n).to_local(vp.wo);
    let mut sum = Vec3::ZERO;
    for (l, wi) in h.l.iter().zip(&h.dirs) {
        sum += vp.bsdf.eval(wo, *wi) * *l;
    }
    sum * (PI / h.l.len() as f32)
}
