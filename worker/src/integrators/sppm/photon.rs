//! The photon pass (docs/design.md, step 3): photon `k` of iteration `i` comes from
//! `(seed, i, k)` alone. Lights are chosen in proportion to power, so all
//! photons start with about the same flux; Russian roulette keeps the
//! flux's largest channel constant. Photons deposit at every non-delta,
//! non-glossy vertex after the first (direct light is Ld's job), into the
//! visible points they arrive in front of.

use super::{IterationPoints, SppmSettings};
use crate::integrators::photon::walk;
use crate::sampling::{Frame, Purpose, Stream};
use crate::scene::Scene;
use glam::Vec3;
use rayon::prelude::*;

use super::partial::{Chunk, Deposit, Deposits};

/// Photons traced in sequence by one task (the sums are exact integers,
/// so this is only the grain of the parallel work).
const CHUNK: u64 = 256;

/// Traces one photon and calls `deposit(region, flux, t)` for each
/// visible point it lands in, t being the distance over the point's radius.
fn trace(
    scene: &Scene,
    pts: &IterationPoints,
    s: &SppmSettings,
    rng: &mut Stream,
    deposit: &mut impl FnMut(u32, Vec3, f32),
) {
    walk(scene, rng, s.max_depth, |hit| {
        // Deposit into the visible points around, from their front side only
        // (a photon from behind is neither flux nor count: Mitsuba 0.6 #145).
        if hit.depth > 0 && !hit.bsdf.is_delta() && !hit.bsdf.is_glossy() {
            let p = hit.sp.p;
            for &i in pts.grid.candidates(p) {
                let vp = &pts.points[i as usize];
                let (d2, r2) = ((vp.p - p).length_squared(), pts.grid.r2[i as usize]);
                if d2 > r2 || vp.n.dot(hit.wo) <= 0.0 {
                    continue;
                }
                let f = Frame::new(vp.n);
                let fr = vp.bsdf.eval(f.to_local(vp.wo), f.to_local(hit.wo));
                let t = if r2 > 0.0 { (d2 / r2).sqrt() } else { 0.0 };
                deposit(vp.pixel, vp.beta * fr * hit.beta, t);
            }
        }
        true
    });
}

/// Traces photons `[first, first + count)` of `iteration` and returns their
/// deposits, weighted by the kernel, in the chunks that traced them: what a
/// [`super::Partial`] adds in any order.
pub fn trace_batch(
    scene: &Scene,
    pts: &IterationPoints,
    s: &SppmSettings,
    iteration: u64,
    first: u64,
    count: u32,
) -> Deposits {
    let end = first + count as u64;
    let regions = (s.width * s.height) as usize;
    let chunks: Vec<u64> = (first..end).step_by(CHUNK as usize).collect();
    chunks
        .par_iter()
        .map(|&c| {
            let mut out: Vec<Deposit> = Vec::new();
            for k in c..(c + CHUNK).min(end) {
                let mut rng = Stream::new(s.seed, Purpose::Photon, iteration, k);
                trace(scene, pts, s, &mut rng, &mut |j, phi, t| {
                    if phi.is_finite() && phi.min_element() >= 0.0 {
                        let (w, wb) = s.kernel.weights(t);
                        out.push((j, phi * w, phi * wb))
                    }
                });
            }
            Chunk::new(out, regions)
        })
        .collect()
}
