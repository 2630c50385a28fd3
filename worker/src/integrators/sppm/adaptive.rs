//! Adaptive Markov chain photon tracing (`--photon-sampler adaptive`):
//! Hachisuka and Jensen, "Robust Adaptive Photon Tracing Using Photon Path
//! Visibility", ACM TOG 30(5), 2011 (HJ11 below). A photon path is a point
//! u of the primary sample space [0, 1)^d, the numbers its walk draws; its
//! visibility V(u) is 1 if it deposits into at least one visible point of
//! this iteration's grid, else 0. Two chains run side by side:
//!
//! - the uniform chain draws every u afresh: step k's is photon k of the
//!   uniform photon pass, the same numbers, whose visible fraction
//!   estimates the normalisation Vc, the integral of V;
//! - the visibility chain's target is V(u) / Vc. When the uniform sample
//!   is visible the two exchange (a replica exchange whose acceptance is
//!   V(u_uniform) = 1); otherwise the visibility chain
//!   proposes a mutation u' of its state, symmetric, accepted if V(u') = 1
//!   (Metropolis-Hastings with a 0/1 target).
//!
//! Each step deposits the visibility chain's state, whose paths are
//! distributed as V / Vc, so with flux f(u) a step's estimate is f(u) Vc:
//! the deposits are scaled by the chain's own Vc, the
//! visible count over its uniform samples. The mutation size d follows
//! HJ11's adaptive rule (a Robbins-Monro step after Andrieu and Thoms
//! 2008): d += (accepted / mutated - 0.234) / mutated after each mutation,
//! so that a quarter of the mutations are accepted.
//!
//! Unlike HJ11's one chain over the whole render, a chain here is a unit
//! of work: chain c of an iteration is its photons [c L, (c + 1) L), traced
//! whole on one thread from (seed, iteration, c) alone and restarted every
//! iteration (docs/design.md, "Adaptive photons"), so the image is the same
//! bits for any number of workers, batches or faults, and iterations stay
//! independent for the error estimate.

use super::partial::Deposit;
use super::photon::{Landing, deposit_all, trace};
use super::{IterationPoints, IterationSettings, KernelWeights, Sequence};
use crate::sampling::{Purpose, Sampler, SobolPhoton, Stream};
use crate::scene::Scene;
use sppm_proto::iteration::PhotonChains;

/// HJ11's target acceptance rate of the mutations (after Roberts et al.'s
/// optimal 0.234).
pub const TARGET_ACCEPTANCE: f64 = 0.234;

/// The mutation size's bounds and its start in every chain.
const D_MIN: f64 = 1.0 / 1024.0;
const D_MAX: f64 = 1.0;
const D_START: f64 = 0.5;

/// A chain's counts: HJ11's uniform samples and visible ones (Vc's), its
/// mutations and those accepted, and the steps that had a state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ChainCounts {
    pub uniform: u64,
    pub visible: u64,
    pub mutated: u64,
    pub accepted: u64,
    pub with_state: u64,
}

impl ChainCounts {
    pub fn add(&mut self, n: &ChainCounts) {
        self.uniform += n.uniform;
        self.visible += n.visible;
        self.mutated += n.mutated;
        self.accepted += n.accepted;
        self.with_state += n.with_state;
    }
}

/// The numbers a photon's walk draws, recorded in `u`: past its end they
/// come from `fresh`, and are kept.
struct Primary<'a, S: Sampler> {
    u: &'a mut Vec<f32>,
    next: usize,
    fresh: &'a mut S,
}

impl<S: Sampler> Sampler for Primary<'_, S> {
    #[inline]
    fn next_f32(&mut self) -> f32 {
        let x = match self.u.get(self.next) {
            Some(&x) => x,
            None => {
                let x = self.fresh.next_f32();
                self.u.push(x);
                x
            }
        };
        self.next += 1;
        x
    }
}

/// Traces the photon whose numbers are `u` (extended from `fresh` where
/// its walk draws more) and returns its deposits into `deps`, kernel
/// weighted: none is V(u) = 0.
fn deposits_of<S: Sampler>(
    (scene, pts, s): (&Scene, &IterationPoints, &IterationSettings),
    u: &mut Vec<f32>,
    fresh: &mut S,
    scratch: &mut Vec<Landing>,
    deps: &mut Vec<Deposit>,
) {
    scratch.clear();
    deps.clear();
    let mut rng = Primary { u, next: 0, fresh };
    trace(scene, s, &mut rng, scratch);
    deposit_all(pts, scratch, &mut |j, phi, t, _| {
        if phi.is_finite() && phi.min_element() >= 0.0 {
            let (w, wb) = s.kernel.weights(t);
            deps.push((j, phi * w, phi * wb));
        }
    });
}

/// A symmetric mutation of `u` into `out`: each number
/// moves by +-r^(1/d + 1) (r uniform, the sign a coin), wrapped to [0, 1),
/// so small moves are likely and any move possible; d = 1 moves as far as
/// r^2, d near 0 barely at all. The move from u to u' is as likely as
/// back, so a proposal is accepted on V(u') alone.
fn mutate(u: &[f32], d: f64, rng: &mut Stream, out: &mut Vec<f32>) {
    out.clear();
    let power = (1.0 / d + 1.0) as f32;
    for &x in u {
        let r = rng.next_f32();
        let (r, sign) = if r < 0.5 {
            (2.0 * r, 1.0)
        } else {
            (2.0 * r - 1.0, -1.0)
        };
        let mut y = x + sign * r.powf(power);
        y -= y.floor();
        // x + a tiny negative move rounds to 1.0 after the wrap.
        out.push(if y < 1.0 { y } else { 0.0 });
    }
}

/// Photon `k`'s uniform numbers (recorded into `u`), as the uniform photon
/// pass draws them.
fn uniform(
    at: (&Scene, &IterationPoints, &IterationSettings),
    (iteration, k): (u64, u64),
    u: &mut Vec<f32>,
    scratch: &mut Vec<Landing>,
    deps: &mut Vec<Deposit>,
) {
    let s = at.2;
    let stream = Stream::new(s.seed, Purpose::Photon, iteration, k);
    u.clear();
    match s.photon_sampler {
        Sequence::Independent => deposits_of(at, u, &mut { stream }, scratch, deps),
        Sequence::Sobol => {
            let mut rng = SobolPhoton::new(s.seed, iteration, k, stream);
            deposits_of(at, u, &mut rng, scratch, deps)
        }
    }
}

/// Tries at most this many uniform photons of their own, before a chain's
/// first step, to find it a visible state: the state then has the target
/// distribution from the first step on. A chain that finds none takes its
/// first visible uniform sample as its state, and its steps before it
/// deposit nothing (they are left out of its normalisation).
fn start_tries(length: u64) -> u64 {
    length
}

/// Traces chain `c` of `iteration` whole and passes each deposit of its
/// steps within `range` (photon indices, [first, end)) to `emit`, scaled:
/// the chain's L steps estimate L Vc E[f] with Vc = visible / L (HJ11's
/// normalisation from all of its uniform samples) and E[f] the mean of
/// f(u) over the S steps that had a state, so each such step deposits its
/// state's f(u) times visible / S. S is L unless the chain found no state
/// before its first step; then it starts at its first visible uniform
/// sample, not darker for it.
pub fn trace_chain(
    at: (&Scene, &IterationPoints, &IterationSettings),
    (chains, iteration, c): (PhotonChains, u64, u64),
    range: (u64, u64),
    emit: &mut impl FnMut(Deposit),
) -> ChainCounts {
    let s = at.2;
    let (first, end) = chains.steps(c);
    let mut n = ChainCounts::default();
    let mut rng = Stream::new(s.seed, Purpose::PhotonChain, iteration, c);
    let (mut scratch, mut deps) = (Vec::new(), Vec::new());
    // The visibility chain's state: its numbers and deposits.
    let (mut state_u, mut state_deps) = (Vec::new(), Vec::new());
    let mut has_state = false;
    for t in 0..start_tries(end - first) {
        let index = c.wrapping_mul(1 << 24).wrapping_add(t);
        let mut start = Stream::new(s.seed, Purpose::PhotonChainStart, iteration, index);
        state_u.clear();
        deposits_of(at, &mut state_u, &mut start, &mut scratch, &mut state_deps);
        if !state_deps.is_empty() {
            has_state = true;
            break;
        }
    }
    // The states deposited by steps within `range`, each with its steps.
    let mut runs: Vec<(Vec<Deposit>, u32)> = Vec::new();
    let mut changed = true;
    let (mut u, mut proposal) = (Vec::new(), Vec::new());
    let mut d = D_START;
    for k in first..end {
        n.uniform += 1;
        uniform(at, (iteration, k), &mut u, &mut scratch, &mut deps);
        if !deps.is_empty() {
            // The replica exchange: the visible uniform sample is the
            // visibility chain's new state.
            n.visible += 1;
            std::mem::swap(&mut state_u, &mut u);
            std::mem::swap(&mut state_deps, &mut deps);
            (has_state, changed) = (true, true);
        } else if has_state {
            mutate(&state_u, d, &mut rng, &mut proposal);
            deposits_of(at, &mut proposal, &mut rng, &mut scratch, &mut deps);
            n.mutated += 1;
            if !deps.is_empty() {
                n.accepted += 1;
                std::mem::swap(&mut state_u, &mut proposal);
                std::mem::swap(&mut state_deps, &mut deps);
                changed = true;
            }
            let rate = n.accepted as f64 / n.mutated as f64;
            d = (d + (rate - TARGET_ACCEPTANCE) / n.mutated as f64).clamp(D_MIN, D_MAX);
        }
        if !has_state {
            continue;
        }
        n.with_state += 1;
        if (range.0..range.1).contains(&k) {
            match runs.last_mut() {
                Some(run) if !changed => run.1 += 1,
                _ => runs.push((state_deps.clone(), 1)),
            }
            changed = false;
        } else {
            changed = true;
        }
    }
    if n.with_state > 0 {
        let vc = (n.visible as f64 / n.with_state as f64) as f32;
        for (deps, steps) in &runs {
            for _ in 0..*steps {
                for &(j, phi, bias) in deps {
                    emit((j, phi * vc, bias * vc));
                }
            }
        }
    }
    n
}
