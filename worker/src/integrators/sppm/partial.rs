//! A worker's partial sums of one iteration's photon pass: per region the
//! kernel-weighted flux, the bias-weighted flux (both as i64 in a fixed
//! unit 2^exponent) and the photon count. Integers add exactly, so the
//! sums are the same bits whatever the grouping of the photons into
//! batches, threads, workers or relays and whatever order they come in:
//! nothing is sorted, every deposit is added where it lands.
//!
//! Overflow is detected on every add, never wrapped: a partial that
//! overflowed is refused when taken.
//!
//! Step 3 of an SPPM/PPM iteration: the worker's sums (docs/design.md, "The iteration, step by step").

use glam::Vec3;
use sppm_proto::iteration::{FluxUnit, RegionSums};

/// One deposit: region, kernel-weighted flux, bias-weighted flux.
pub type Deposit = (u32, Vec3, Vec3);

/// Regions per stripe of a partial. A stripe's sums (52 bytes a region,
/// 0.85 MB) stay in one core's L2 cache while a batch is added, and the
/// stripes are added on all cores at once (measured at 512 x 512: adding
/// 6.1 M deposits in trace order took 304 ms on one thread, cache misses
/// nearly all of it).
pub const STRIPE: usize = 16384;

/// The deposits of one chunk of photons, grouped by the stripe they land
/// in (a counting sort, done on the tracing thread).
#[derive(Clone, Debug, Default)]
pub struct Chunk {
    deposits: Vec<Deposit>,
    /// `deposits[starts[s]..starts[s + 1]]` land in stripe `s`.
    starts: Vec<u32>,
}

impl Chunk {
    /// Groups `deposits` into an image of `regions` regions; every region
    /// index must be below `regions`.
    pub fn new(deposits: Vec<Deposit>, regions: usize) -> Chunk {
        let stripes = regions.div_ceil(STRIPE).max(1);
        let mut starts = vec![0u32; stripes + 1];
        if stripes == 1 {
            starts[1] = deposits.len() as u32;
            return Chunk { deposits, starts };
        }
        for d in &deposits {
            starts[d.0 as usize / STRIPE + 1] += 1;
        }
        for s in 0..stripes {
            starts[s + 1] += starts[s];
        }
        let mut next = starts.clone();
        let mut sorted = vec![(0, Vec3::ZERO, Vec3::ZERO); deposits.len()];
        for d in deposits {
            let s = d.0 as usize / STRIPE;
            sorted[next[s] as usize] = d;
            next[s] += 1;
        }
        Chunk {
            deposits: sorted,
            starts,
        }
    }

    /// The deposits landing in stripe `s`.
    fn stripe(&self, s: usize) -> &[Deposit] {
        match (self.starts.get(s), self.starts.get(s + 1)) {
            (Some(&a), Some(&b)) => &self.deposits[a as usize..b as usize],
            _ => &[],
        }
    }

    pub fn len(&self) -> usize {
        self.deposits.len()
    }

    pub fn is_empty(&self) -> bool {
        self.deposits.is_empty()
    }
}

/// The deposits of one batch: lists of deposits in the chunks that traced
/// them, and, for a batch whose deposits outgrew a bound of the regions
/// ([`super::photon::trace_batch`]), dense sums of the rest (one per
/// tracing thread at most). Nothing of it is in a worker's partial until
/// added ([`Partial::add_all`]), so a cancelled batch is dropped whole.
#[derive(Default)]
pub struct Deposits {
    pub chunks: Vec<Chunk>,
    pub dense: Vec<Partial>,
    /// The batch's uniform photons and those that deposited into a
    /// visible point; with photon chains, the counts of the chains traced
    /// for the batch (whole, also where the batch has only some of their
    /// steps), their mutations too.
    pub counts: super::adaptive::ChainCounts,
}

impl From<Vec<Chunk>> for Deposits {
    fn from(chunks: Vec<Chunk>) -> Deposits {
        Deposits {
            chunks,
            dense: Vec::new(),
            counts: Default::default(),
        }
    }
}

impl Deposits {
    /// Bytes held by the lists and the dense sums.
    pub fn bytes(&self) -> usize {
        let lists: usize = self.chunks.iter().map(|c| c.deposits.capacity()).sum();
        let dense: usize = self.dense.iter().map(|p| p.m.len()).sum();
        lists * std::mem::size_of::<Deposit>() + dense * DENSE_BYTES
    }
}

/// Bytes a region of a [`Partial`]: two flux sums and a count.
pub const DENSE_BYTES: usize = 2 * 24 + 4;

/// `x * scale` in units, rounded half away from zero, or `None` if not
/// finite or its magnitude reaches 2^62 (room for two such to add without
/// overflow). (Truncating `v + 0.5 sign(v)` is one
/// instruction where `f64::round` is a library call; products of an f32 and
/// a power of two are exact in f64, so the two agree.)
#[inline]
fn quantize_scaled(x: f32, scale: f64) -> Option<i64> {
    let v = x as f64 * scale;
    (v.abs() < 4.611_686_018_427_388e18).then(|| (v + 0.5f64.copysign(v)) as i64)
}

/// A deposit or sum did not fit the fixed point.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error(
    "a region's photon sums overflowed the fixed-point unit 2^{exponent} (W); \
     fewer photons per iteration would fit"
)]
pub struct Overflow {
    pub exponent: i32,
}

/// Dense per-region accumulators. Plain integers, not atomics: a worker
/// adds a finished batch to its partial in one go, under the lock that
/// also orders it with a take (atomic adds from the tracing threads cost
/// some 7 locked instructions a deposit and would add a batch that is
/// cancelled half-way).
pub struct Partial {
    unit: FluxUnit,
    phi: Vec<[i64; 3]>,
    bias: Vec<[i64; 3]>,
    m: Vec<u32>,
    overflow: bool,
}

type StripeMut<'a> = ((&'a mut [u32], &'a mut [[i64; 3]]), &'a mut [[i64; 3]]);

/// Adds one deposit's count and quantized sums to a region's; `false`, and
/// the sums that did not fit left alone, on overflow.
#[inline]
fn add_one(
    (m, sum, sum_b): (&mut u32, &mut [i64; 3], &mut [i64; 3]),
    (phi, bias): (Vec3, Vec3),
    scale: f64,
) -> bool {
    let mut ok = match m.checked_add(1) {
        Some(v) => {
            *m = v;
            true
        }
        None => false,
    };
    for c in 0..3 {
        let q = quantize_scaled(phi[c], scale)
            .zip(quantize_scaled(bias[c], scale))
            .and_then(|(p, b)| Some((sum[c].checked_add(p)?, sum_b[c].checked_add(b)?)));
        match q {
            Some((p, b)) => (sum[c], sum_b[c]) = (p, b),
            None => ok = false,
        }
    }
    ok
}

/// Adds one region's sums of another partial in the same unit; `false`,
/// and the sums that did not fit left alone, on overflow.
#[inline]
fn add_sums(
    (m, sum, sum_b): (&mut u32, &mut [i64; 3], &mut [i64; 3]),
    (dm, dsum, dsum_b): (u32, [i64; 3], [i64; 3]),
) -> bool {
    let mut ok = match m.checked_add(dm) {
        Some(v) => {
            *m = v;
            true
        }
        None => false,
    };
    for c in 0..3 {
        match sum[c]
            .checked_add(dsum[c])
            .zip(sum_b[c].checked_add(dsum_b[c]))
        {
            Some((p, b)) => (sum[c], sum_b[c]) = (p, b),
            None => ok = false,
        }
    }
    ok
}

impl Partial {
    pub fn new(regions: usize, unit: FluxUnit) -> Partial {
        Partial {
            unit,
            phi: vec![[0; 3]; regions],
            bias: vec![[0; 3]; regions],
            m: vec![0; regions],
            overflow: false,
        }
    }

    /// An empty partial for `regions` regions in `unit`, in this one's
    /// memory if it is the right size: a fresh one's pages are faulted in
    /// by the first batch's adds (measured: +55 ms for 13.6 MB at 512 x 512).
    pub fn reuse(mut self, regions: usize, unit: FluxUnit) -> Partial {
        if self.m.len() != regions {
            return Partial::new(regions, unit);
        }
        self.m.fill(0);
        self.phi.fill([0; 3]);
        self.bias.fill([0; 3]);
        self.overflow = false;
        self.unit = unit;
        self
    }

    pub fn unit(&self) -> FluxUnit {
        self.unit
    }

    /// Adds one deposit; `false` (and the partial poisoned) if it did not fit.
    pub fn add(&mut self, (j, phi, bias): Deposit) -> bool {
        let j = j as usize;
        let scale = self.unit.per_watt();
        let ok = add_one(
            (&mut self.m[j], &mut self.phi[j], &mut self.bias[j]),
            (phi, bias),
            scale,
        );
        self.overflow |= !ok;
        ok
    }

    /// Adds `deposits` one by one, in order (for a chunk of a batch too
    /// large to hold as lists: see [`Deposits`]).
    pub fn add_each(&mut self, deposits: &[Deposit]) {
        let scale = self.unit.per_watt();
        let mut ok = true;
        for &(j, phi, bias) in deposits {
            let j = j as usize;
            let sums = (&mut self.m[j], &mut self.phi[j], &mut self.bias[j]);
            ok &= add_one(sums, (phi, bias), scale);
        }
        self.overflow |= !ok;
    }

    /// Adds every deposit of a batch, stripe by stripe on as many threads
    /// as the rayon pool has (`on_threads`).
    pub fn add_all(&mut self, deposits: &Deposits) {
        // Dense sums of other regions or another unit cannot be added:
        // refused as an overflow would be (they never are: a batch is
        // traced for its iteration's partial).
        let fits = |p: &Partial| p.m.len() == self.m.len() && p.unit == self.unit;
        self.overflow |= deposits.dense.iter().any(|p| p.overflow || !fits(p));
        let dense: Vec<&Partial> = deposits.dense.iter().filter(|p| fits(p)).collect();
        let scale = self.unit.per_watt();
        let stripes = self
            .m
            .chunks_mut(STRIPE)
            .zip(self.phi.chunks_mut(STRIPE))
            .zip(self.bias.chunks_mut(STRIPE))
            .enumerate();
        let add_stripe = |(s, ((m, phi), bias)): (usize, StripeMut)| {
            let base = (s * STRIPE) as u32;
            let mut ok = true;
            for chunk in &deposits.chunks {
                for &(j, p, b) in chunk.stripe(s) {
                    let k = (j - base) as usize;
                    ok &= add_one((&mut m[k], &mut phi[k], &mut bias[k]), (p, b), scale);
                }
            }
            let at = base as usize..base as usize + m.len();
            for d in &dense {
                let (dm, dphi, dbias) = (&d.m[at.clone()], &d.phi[at.clone()], &d.bias[at.clone()]);
                for k in 0..m.len() {
                    if dm[k] == 0 {
                        continue;
                    }
                    ok &= add_sums(
                        (&mut m[k], &mut phi[k], &mut bias[k]),
                        (dm[k], dphi[k], dbias[k]),
                    );
                }
            }
            ok
        };
        let total: usize = deposits.chunks.iter().map(Chunk::len).sum::<usize>()
            + deposits.dense.iter().map(|p| p.m.len()).sum::<usize>();
        let threads = rayon::current_num_threads().min(total.div_ceil(1 << 16));
        let ok = on_threads(stripes, threads, add_stripe)
            .into_iter()
            .fold(true, |a, b| a & b);
        self.overflow |= !ok;
    }

    /// The sums so far, leaving the partial empty; `Err` (and empty) if
    /// anything overflowed.
    pub fn take(&mut self) -> Result<RegionSums, Overflow> {
        let stripes = self
            .m
            .chunks_mut(STRIPE)
            .zip(self.phi.chunks_mut(STRIPE))
            .zip(self.bias.chunks_mut(STRIPE))
            .enumerate();
        let mut pieces = on_threads(
            stripes,
            rayon::current_num_threads(),
            |(k, ((m, phi), bias)): (usize, StripeMut)| {
                let mut s = RegionSums::default();
                for j in 0..m.len() {
                    let m = std::mem::take(&mut m[j]);
                    if m == 0 {
                        continue;
                    }
                    s.regions.push((k * STRIPE + j) as u32);
                    s.m.push(m);
                    s.phi.push(std::mem::take(&mut phi[j]));
                    s.bias.push(std::mem::take(&mut bias[j]));
                }
                (k, s)
            },
        );
        pieces.sort_unstable_by_key(|p| p.0);
        let mut s = RegionSums::default();
        for (_, p) in pieces {
            s.regions.extend(p.regions);
            s.m.extend(p.m);
            s.phi.extend(p.phi);
            s.bias.extend(p.bias);
        }
        if std::mem::take(&mut self.overflow) {
            return Err(Overflow {
                exponent: self.unit.exponent,
            });
        }
        Ok(s)
    }
}

/// `f` of every item, on up to `threads` scoped threads that take the
/// items in turn; the results in no particular order. Plain threads, not
/// the rayon pool: a partial is added to and taken from outside the pool
/// while the pool traces (its tasks would wait behind the pool's work;
/// measured: a worker of one thread lost 30% of its photons/s that way).
fn on_threads<I, R>(items: I, threads: usize, f: impl Fn(I::Item) -> R + Sync) -> Vec<R>
where
    I: Iterator + Send,
    I::Item: Send,
    R: Send,
{
    if threads <= 1 {
        return items.map(f).collect();
    }
    let queue = std::sync::Mutex::new(items);
    std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| {
                    let mut out = Vec::new();
                    loop {
                        // (Not `while let`: its guard would live through
                        // the body and serialise the work.)
                        let next = queue.lock().unwrap().next();
                        let Some(item) = next else { break out };
                        out.push(f(item));
                    }
                })
            })
            .collect();
        handles
            .into_iter()
            .flat_map(|h| h.join().expect("the work of a partial does not panic"))
            .collect()
    })
}

#[cfg(test)]
#[path = "tests_partial.rs"]
mod tests;
