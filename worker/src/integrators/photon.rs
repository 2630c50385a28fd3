//! A photon's path, for every photon integrator (SPPM, PPM, classic photon
//! mapping): emitted by `scene::light::emit`, then at each surface shown to
//! the integrator ([`walk`]) and scattered by the BSDF with Russian
//! roulette ([`scatter`]). The random numbers are drawn in one order
//! (emission, then per bounce the BSDF sample and the roulette), so a
//! photon's path is a function of its stream alone.

use crate::bsdf::Bsdf;
use crate::geometry::offset_origin;
use crate::integrators::shading_normal;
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
        let Some(hit) = scene.accel.intersect(o, d, f32::INFINITY) else {
            break;
        };
        let sp = scene.surface(&hit);
        let mat = scene.material_of(hit.tri);
        let wo = -d;
        let bsdf = mat.bsdf(&scene.textures, sp.uv);
        let Some(n) = shading_normal(&bsdf, sp.ng, wo, mat.double_sided) else {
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

/// A photon's next direction at `sp` (shading normal `n`): the BSDF
/// sampled (three numbers), then Russian roulette (one more) that survives
/// with the ratio of the largest channels, so the survivor carries the
/// flux of the absorbed photons. `None`: absorbed. Else the new origin,
/// direction and flux.
#[inline]
pub fn scatter(
    bsdf: &Bsdf,
    n: Vec3,
    wo_world: Vec3,
    sp: &SurfacePoint,
    beta: Vec3,
    rng: &mut impl Sampler,
) -> Option<(Vec3, Vec3, Vec3)> {
    let frame = Frame::new(n);
    let (u_lobe, u_dir, u_rr) = (rng.next_f32(), rng.next_2d(), rng.next_f32());
    let bs = bsdf.sample(frame.to_local(wo_world), u_dir, u_lobe)?;
    let beta_new = beta * bs.weight;
    let q = (beta_new.max_element() / beta.max_element()).min(1.0);
    if !(u_rr < q) {
        return None;
    }
    let wi = frame.to_world(bs.wi);
    Some((offset_origin(sp.p, sp.ng, wi, sp.offset), wi, beta_new / q))
}
