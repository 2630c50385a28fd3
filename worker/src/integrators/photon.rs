//! A photon's path, for every photon integrator (SPPM, PPM, classic photon
//! mapping): emitted by `scene::light::emit`, then at each surface shown to
//! the integrator ([`walk`]) and scattered by the BSDF with Russian
//! roulette ([`scatter`]). The random numbers are drawn in one order
//! (emission, then per bounce the BSDF sample and the roulette), so a
//! photon's path is a function of its stream alone.
//!
//! Step 3 of an SPPM/PPM iteration: a photon's walk (docs/design.md, "The iteration, step by step").

use crate::bsdf::Bsdf;
use crate::geometry::offset_origin;
use crate::integrators::{leaves_as_sampled, shading_normal};
use crate::sampling::{Frame, Sampler};
use crate::scene::light::emit;
use crate::scene::{Scene, SurfacePoint};
use glam::Vec3;

/// A surface a photon reached, from its front (or either side of a
/// two-sided surface).
pub struct PhotonHit<'a> {
    /// Bounces before this one (0: the first surface after emission).
    pub depth: u32,
    pub sp: &'a SurfacePoint,
    pub bsdf: &'a Bsdf,
    /// Direction back towards where the photon came from (world).
    pub wo: Vec3,
    /// The photon's flux.
    pub beta: Vec3,
}

/// Traces one photon drawn from `rng`: `at(hit)` sees every surface it
/// reaches and returns false to end the path there; the back of a
/// one-sided surface absorbs; `max_depth` (0: unbounded) bounds the
/// bounces. Returns the rays traced (for the throughput benchmark: a
/// path's rays depend on its stream alone, not on `at`'s work, as long as
/// `at` returns true).
pub fn walk(
    scene: &Scene,
    rng: &mut impl Sampler,
    max_depth: u32,
    mut at: impl FnMut(&PhotonHit) -> bool,
) -> u32 {
    let Some((mut o, mut d, mut beta, _)) = emit(scene, rng) else {
        return 0;
    };
    if !(beta.max_element() > 0.0) || !beta.is_finite() {
        return 0;
    }
    let mut depth = 0u32;
    let mut rays = 0u32;
    loop {
        rays += 1;
        let Some(hit) = scene.intersect(o, d, f32::INFINITY) else {
            break;
        };
        beta *= scene.transmittance(&hit, d);
        let sp = scene.surface(&hit);
        let mat = scene.material_of(hit.tri);
        let wo = -d;
        let bsdf = mat.bsdf(&scene.textures, sp.uv);
        let Some(n) = shading_normal(&bsdf, &sp, wo, mat.double_sided) else {
            break;
        };
        let seen = PhotonHit {
            depth,
            sp: &sp,
            bsdf: &bsdf,
            wo,
            beta,
        };
        if !at(&seen) {
            break;
        }
        depth += 1;
        if max_depth > 0 && depth >= max_depth {
            break;
        }
        let Some(next) = scatter(&bsdf, n, wo, &sp, beta, rng) else {
            break;
        };
        (o, d, beta) = next;
    }
    rays
}

/// A photon's next direction at `sp` (frame normal `n`, from
/// [`shading_normal`]): the BSDF sampled (three numbers, a fourth where a
/// shading normal is the frame), then Russian roulette (one more) that
/// survives with the ratio of the largest channels, so the survivor
/// carries the flux of the absorbed photons. `None`: absorbed. Else the
/// new origin, direction and flux.
#[inline]
pub fn scatter(
    bsdf: &Bsdf,
    n: Vec3,
    wo_world: Vec3,
    sp: &SurfacePoint,
    beta: Vec3,
    rng: &mut impl Sampler,
) -> Option<(Vec3, Vec3, Vec3)> {
    let (u_lobe, u_dir, u_rr) = (rng.next_f32(), rng.next_2d(), rng.next_f32());
    let (wi, weight) = if sp.ns == sp.ng {
        let frame = Frame::new(n);
        let bs = bsdf.sample(frame.to_local(wo_world), u_dir, u_lobe)?;
        (frame.to_world(bs.wi), bs.weight)
    } else {
        adjoint_sample(bsdf, n, wo_world, sp, (u_lobe, u_dir, rng.next_f32()))?
    };
    let beta_new = beta * weight;
    if !beta_new.is_finite() {
        return None;
    }
    let q = (beta_new.max_element() / beta.max_element()).min(1.0);
    if !(u_rr < q) {
        return None;
    }
    Some((offset_origin(sp.p, sp.ng, wi, sp.offset), wi, beta_new / q))
}

/// The share of a photon's samples at a smooth opaque vertex spent on the
/// directions between the geometric and the shading horizon.
const SLIVER_SHARE: f32 = 0.125;

/// A photon's scattering where a shading normal differs from the facet's:
/// the transpose of what a camera path does there, so that the photon
/// mappers solve the path tracer's equation (docs/design.md, "Shading
/// normals"). A camera path picks its frame by its `wo`: the shading
/// normal, or the facet's where `wo` is below the shading horizon but
/// above the facet (the "sliver"). So for a photon arriving from `wo` and
/// leaving along `wi`, the frame is `wi`'s:
///
/// - `wi` above both horizons: the shading frame, flux weighted by the
///   adjoint BSDF's correction (Veach 1997, eq. 5.17) f |wi.ns| / pdf times
///   |wo.ns| |wi.ng| / (|wo.ng| |wi.ns|), since a photon's flux is per unit
///   of geometric area while the BSDF's cosine is the shading normal's.
///   Nothing (f = 0) for a photon that arrived from the sliver.
/// - `wi` in the sliver: the facet's frame, flux f |wi.ng| / pdf.
///
/// The two sets of directions are disjoint, so a choice between sampling
/// each (`u.3`, [`SLIVER_SHARE`]) with the chosen one's weight over its
/// probability is unbiased; a sample outside its own set is absorbed.
/// Glass keeps the front as +z and takes the correction alone. `n` is the
/// frame [`shading_normal`] gave `wo`.
#[inline]
fn adjoint_sample(
    bsdf: &Bsdf,
    n: Vec3,
    wo: Vec3,
    sp: &SurfacePoint,
    (u_lobe, u_dir, u_frame): (f32, glam::Vec2, f32),
) -> Option<(Vec3, Vec3)> {
    let ng = crate::integrators::facing(sp.ng, n);
    let ns = crate::integrators::facing(sp.ns, ng);
    let sample = |normal: Vec3| {
        let frame = Frame::new(normal);
        let bs = bsdf.sample(frame.to_local(wo), u_dir, u_lobe)?;
        Some((frame.to_world(bs.wi), bs.weight))
    };
    let adjoint = |wi: Vec3| (wo.dot(ns) * wi.dot(ng)).abs() / (wo.dot(ng) * wi.dot(ns)).abs();
    if bsdf.two_sided_interface() {
        let (wi, w) = sample(n)?;
        if !leaves_as_sampled(sp.ng, n, wo, wi) {
            return None;
        }
        return Some((wi, if n == ns { w * adjoint(wi) } else { w }));
    }
    let arrived_in_sliver = wo.dot(ns) <= 0.0;
    if u_frame < SLIVER_SHARE || arrived_in_sliver {
        // Into the sliver, in the facet's frame.
        let (wi, w) = sample(ng)?;
        if !(wi.dot(ng) > 0.0 && wi.dot(ns) <= 0.0) {
            return None;
        }
        let p = if arrived_in_sliver { 1.0 } else { SLIVER_SHARE };
        Some((wi, w / p))
    } else {
        // Above both horizons, in the shading frame.
        let (wi, w) = sample(ns)?;
        if !(wi.dot(ng) > 0.0 && wi.dot(ns) > 0.0) {
            return None;
        }
        Some((wi, w * (adjoint(wi) / (1.0 - SLIVER_SHARE))))
    }
}
