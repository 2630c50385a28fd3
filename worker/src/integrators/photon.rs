//! What photons do at a surface, for every photon integrator (SPPM, PPM,
//! classic photon mapping): scatter by the BSDF, then Russian roulette.
//! Where they start is `scene::light::emit`.

use crate::bsdf::Bsdf;
use crate::geometry::offset_origin;
use crate::sampling::{Frame, Stream};
use crate::scene::SurfacePoint;
use glam::Vec3;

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
    rng: &mut Stream,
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
