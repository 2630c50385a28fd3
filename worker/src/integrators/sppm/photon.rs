//! The photon pass (docs/design.md, step 3): photon `k` of iteration `i` comes from
//! `(seed, i, k)` alone. Lights are chosen in proportion to power, so all
//! photons start with about the same flux; Russian roulette keeps the
//! flux's largest channel constant. Photons deposit at every non-delta,
//! non-glossy vertex after the first (direct light is Ld's job), into the
//! visible points they arrive in front of.

use super::{IterationPoints, IterationSettings, KernelWeights, Sequence};
use crate::integrators::photon::walk;
use crate::sampling::{Purpose, Sampler, SobolPhoton, Stream};
use crate::scene::Scene;
use glam::Vec3;
use rayon::prelude::*;

use super::partial::{Chunk, Deposit, Deposits, Partial};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};

/// Photons traced in sequence by one task (the sums are exact integers,
/// so this is only the grain of the parallel work).
const CHUNK: u64 = 256;

/// Deposits a chunk gathers (0.46 MB), checked after each group of
/// [`LANDINGS`] landings; then it adds them to its thread's dense sums and
/// goes on.
const CHUNK_DEPOSITS: usize = 1 << 14;

/// Deposits a batch keeps as lists, at most: 16 a region, or 2^20 (29 MB)
/// for a small image. A batch's deposits are added to the partial stripe
/// by stripe, in cache, which is why they are kept; beyond this they go to
/// dense sums of the thread that traced them. At 256 x 256 on cornell-box
/// a default batch (a quarter of the iteration's photons, 23 deposits a
/// photon at iteration 0, measured) holds 6 a region and never reaches it;
/// a white furnace of albedo 0.99 at 32 x 32 (16,384 photons) peaked at
/// 1.1 GB in the worker without the bound, 60 MB with it (benches/HISTORY.md).
fn kept_deposits(regions: usize) -> usize {
    (16 * regions).max(1 << 20)
}

/// Bytes a batch of an image of `regions` regions holds at most, traced on
/// `threads` threads: its kept deposits, a chunk's deposits and dense sums
/// for each thread (and on each thread the deposits of one group of
/// [`LANDINGS`] landings more, which are counted after the group).
pub fn batch_bytes_bound(regions: usize, threads: usize) -> usize {
    let d = std::mem::size_of::<Deposit>();
    (kept_deposits(regions) + threads * CHUNK_DEPOSITS) * d
        + threads * regions * super::partial::DENSE_BYTES
}

/// Where a photon may deposit: a non-delta, non-glossy vertex after the
/// first.
#[derive(Clone, Copy)]
pub(super) struct Landing {
    p: Vec3,
    /// Direction back towards where the photon came from.
    wo: Vec3,
    /// The photon's flux.
    beta: Vec3,
    /// |wo . ng| at the landing: what turns the flux into the density of
    /// the incident radiance's projection on its own facet, for a visible
    /// point with a shading normal ([`VisiblePoint::photon_weight`]).
    cos_g: f32,
    /// The photon's place in its chunk (its visibility's bit), set by the
    /// caller of [`trace`].
    photon: u32,
}

/// Landings a chunk gathers before it deposits them, in one pass over the
/// grid whose loads run ahead of the hits
/// ([`Grid::within_each`](super::grid::Grid::within_each)).
const LANDINGS: usize = 64;

/// Traces one photon and pushes each vertex it may deposit at.
pub(super) fn trace(
    scene: &Scene,
    s: &IterationSettings,
    rng: &mut impl Sampler,
    out: &mut Vec<Landing>,
) {
    walk(scene, rng, s.max_photon_depth, |hit| {
        if hit.depth > 0 && !hit.bsdf.is_delta() && !hit.bsdf.is_glossy() {
            out.push(Landing {
                p: hit.sp.p,
                wo: hit.wo,
                beta: hit.beta,
                cos_g: hit.wo.dot(hit.sp.ng).abs(),
                photon: 0,
            });
        }
        true
    });
}

/// Calls `deposit(region, flux, t, photon)` for each visible point a
/// landing is in, t being the distance over the point's radius and
/// `photon` the landing's [`Landing::photon`].
pub(super) fn deposit_all(
    pts: &IterationPoints,
    landings: &[Landing],
    deposit: &mut impl FnMut(u32, Vec3, f32, u32),
) {
    let mut ps = [Vec3::ZERO; LANDINGS];
    for group in landings.chunks(LANDINGS) {
        for (p, l) in ps.iter_mut().zip(group) {
            *p = l.p;
        }
        pts.grid.within_each(&ps[..group.len()], |k, near, d2| {
            let hit = &group[k];
            // From the point's front side only (a photon from behind is
            // neither flux nor count: Mitsuba 0.6 #145).
            if near.n.dot(hit.wo) <= 0.0 {
                return;
            }
            // beta f (Lambert: stored with the grid; else evaluated).
            let w = near.weight().unwrap_or_else(|| {
                pts.points[near.index as usize].photon_weight(hit.wo, hit.cos_g)
            });
            let r2 = near.r2;
            let t = if r2 > 0.0 { (d2 / r2).sqrt() } else { 0.0 };
            deposit(near.pixel, w * hit.beta, t, hit.photon);
        });
    }
}

/// Traces photons `[first, first + count)` of `iteration` and returns their
/// deposits, weighted by the kernel, in the chunks that traced them, and
/// past [`kept_deposits`] as dense sums in the settings' flux unit: what a [`Partial`] adds
/// in any order. At most [`batch_bytes_bound`] bytes are held.
pub fn trace_batch(
    scene: &Scene,
    pts: &IterationPoints,
    s: &IterationSettings,
    photons: (u64, u64, u32),
) -> Deposits {
    let limit = kept_deposits(s.width as usize * s.height as usize);
    trace_batch_keeping(scene, pts, s, photons, limit)
}

/// [`trace_batch`], keeping at most `limit` deposits as lists.
pub(super) fn trace_batch_keeping(
    scene: &Scene,
    pts: &IterationPoints,
    s: &IterationSettings,
    (iteration, first, count): (u64, u64, u32),
    limit: usize,
) -> Deposits {
    let end = first + count as u64;
    let regions = s.width as usize * s.height as usize;
    // The parallel work: chunks of CHUNK photons, or the photon chains
    // that have steps in the batch (`adaptive`: each traced whole).
    let chunks: Vec<u64> = match s.photon_chains {
        None => (first..end).step_by(CHUNK as usize).collect(),
        Some(ch) if count > 0 => {
            let l = ch.length as u64;
            (first / l..=(end - 1) / l).collect()
        }
        Some(_) => Vec::new(),
    };
    let kept = AtomicUsize::new(0);
    // A chunk's deposits as the last chunk's, to reserve (a list grown by
    // doubling is copied some 12 times: memmove was 1.8% of the profile).
    let last = AtomicUsize::new(0);
    let dense: Vec<Mutex<Option<Partial>>> = (0..rayon::current_num_threads())
        .map(|_| Mutex::new(None))
        .collect();
    // Into this thread's dense sums (made when first needed).
    let add_dense = |out: &[Deposit]| {
        let slot = rayon::current_thread_index().unwrap_or(0) % dense.len();
        let mut d = dense[slot].lock().unwrap();
        d.get_or_insert_with(|| Partial::new(regions, s.flux))
            .add_each(out);
    };
    let counts = Mutex::new(super::adaptive::ChainCounts::default());
    // A chunk's deposits kept as a list, or, past `limit`, added to the
    // thread's dense sums.
    let keep = |out: Vec<Deposit>| {
        last.store(out.len(), Relaxed);
        if kept.fetch_add(out.len(), Relaxed) + out.len() > limit {
            kept.fetch_sub(out.len(), Relaxed);
            add_dense(&out);
            return None;
        }
        Some(Chunk::new(out, regions))
    };
    let chunks = chunks
        .par_iter()
        .filter_map(|&c| {
            let guess = last.load(Relaxed);
            let mut out: Vec<Deposit> = Vec::with_capacity((guess + guess / 8).min(CHUNK_DEPOSITS));
            if let Some(ch) = s.photon_chains {
                let at = (scene, pts, s);
                let n =
                    super::adaptive::trace_chain(at, (ch, iteration, c), (first, end), &mut |d| {
                        out.push(d);
                        if out.len() >= CHUNK_DEPOSITS {
                            add_dense(&out);
                            out.clear();
                        }
                    });
                counts.lock().unwrap().add(&n);
                return keep(out);
            }
            let mut landings = Vec::with_capacity(2 * LANDINGS);
            let last_photon = (c + CHUNK).min(end);
            // Bit k - c: photon k deposited into a visible point (HJ11's
            // V(u) = 1), for the visible share of uniform photons that
            // `--photon-sampler auto` decides on.
            let mut visible = [0u64; CHUNK as usize / 64];
            for k in c..last_photon {
                let stream = Stream::new(s.seed, Purpose::Photon, iteration, k);
                let before = landings.len();
                match s.photon_sampler {
                    Sequence::Independent => trace(scene, s, &mut { stream }, &mut landings),
                    Sequence::Sobol => {
                        let mut rng = SobolPhoton::new(s.seed, iteration, k, stream);
                        trace(scene, s, &mut rng, &mut landings)
                    }
                }
                for l in &mut landings[before..] {
                    l.photon = (k - c) as u32;
                }
                if landings.len() < LANDINGS && k + 1 < last_photon {
                    continue;
                }
                let mut dep = |j, phi: Vec3, t, photon: u32| {
                    if phi.is_finite() && phi.min_element() >= 0.0 {
                        let (w, wb) = s.kernel.weights(t);
                        out.push((j, phi * w, phi * wb));
                        visible[photon as usize / 64] |= 1 << (photon % 64);
                    }
                };
                deposit_all(pts, &landings, &mut dep);
                landings.clear();
                if out.len() >= CHUNK_DEPOSITS {
                    add_dense(&out);
                    out.clear();
                }
            }
            let seen = super::adaptive::ChainCounts {
                uniform: last_photon - c,
                visible: visible.iter().map(|b| b.count_ones() as u64).sum(),
                ..Default::default()
            };
            counts.lock().unwrap().add(&seen);
            keep(out)
        })
        .collect();
    Deposits {
        chunks,
        dense: dense
            .into_iter()
            .filter_map(|d| d.into_inner().unwrap())
            .collect(),
        counts: counts.into_inner().unwrap(),
    }
}
