//! Workers' partials of an iteration's photon pass: checked from the wire
//! (nothing unchecked reaches the statistics), their photon ranges held to
//! exactly once ([`Coverage`]), and summed ([`sum_partials`]). The sums are
//! exact integers in the iteration's [`FluxUnit`], so the result is the
//! same bits for any split of the photons into batches, workers and
//! partials and any order they arrive in.
//!
//! Steps 3 and 4 of an SPPM/PPM iteration: the partials checked, covered once and summed (docs/design.md, "The iteration, step by step").

use crate::cluster::Fault;
use rayon::prelude::*;
use sppm_proto::iteration::RegionSums;
use sppm_proto::pb;

/// Photon ranges (first, count).
pub type Ranges = Vec<(u64, u32)>;

/// The most copies of the iteration's photons one partial may hold: each
/// straggling batch has at most one backup out, so two copies of every
/// photon is already more than a good subtree brings.
pub const MAX_COPIES: u64 = 2;

/// One worker's checked partial.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CheckedPartial {
    /// Photon ranges (first, count) it covers, in order of `first`; they
    /// overlap where a relay added two copies of a batch.
    pub ranges: Vec<(u64, u32)>,
    pub arrays: RegionSums,
}

impl CheckedPartial {
    /// Checks a worker's partial of `iteration` (of `photons` photons) for
    /// an image of `regions` pixels; `Err` says what was wrong.
    pub fn check(
        msg: &pb::PhotonPartial,
        iteration: u64,
        photons: u64,
        regions: usize,
    ) -> Result<CheckedPartial, Fault> {
        let all = (0, regions.min(u32::MAX as usize) as u32);
        Self::check_in(msg, iteration, photons, regions, all)
    }

    /// [`CheckedPartial::check`] of a stripe's partial: its regions must all lie
    /// in `bounds` ([`codec::stripe_bounds`](sppm_proto::codec::stripe_bounds)).
    pub fn check_in(
        msg: &pb::PhotonPartial,
        iteration: u64,
        photons: u64,
        regions: usize,
        bounds: (u32, u32),
    ) -> Result<CheckedPartial, Fault> {
        if msg.iteration != iteration {
            return Err(Fault::data_loss(format!(
                "answered with a partial of iteration {} for {iteration}",
                msg.iteration
            )));
        }
        // In order of their first photon; they overlap only where a relay
        // added two copies of a batch. No photon may be in more copies
        // than there could be workers tracing it at once: a bound on the
        // work a hostile or broken relay can make us trace apart.
        let (mut first, mut held) = (0u64, 0u64);
        let mut ranges = Vec::with_capacity(msg.ranges.len());
        for r in &msg.ranges {
            let last = r.first.checked_add(r.count as u64);
            if r.count == 0 || r.first < first || last.is_none_or(|l| l > photons) {
                return Err(Fault::data_loss(format!(
                    "partial range [{}, +{}) is empty, out of order or past photon {photons}",
                    r.first, r.count
                )));
            }
            first = r.first;
            held += r.count as u64;
            if held > photons.saturating_mul(MAX_COPIES) {
                return Err(Fault::data_loss(format!(
                    "a partial holds more than {MAX_COPIES} copies of the iteration's {photons} photons"
                )));
            }
            ranges.push((r.first, r.count));
        }
        let arrays = RegionSums::decode_stripe(msg, regions, bounds)?;
        if ranges.is_empty() && !arrays.regions.is_empty() {
            return Err(Fault::data_loss("a partial of no photons has sums"));
        }
        Ok(CheckedPartial { ranges, arrays })
    }
}

/// Which photons of an iteration the accepted partials cover: each photon
/// at most once, and the iteration is merged only once all are.
#[derive(Clone, Debug, Default)]
pub struct Coverage {
    /// Disjoint [start, end), sorted.
    covered: Vec<(u64, u64)>,
}

impl Coverage {
    /// Whether none of `ranges` is covered yet.
    pub fn disjoint(&self, ranges: &[(u64, u32)]) -> bool {
        ranges.iter().all(|&(f, c)| {
            let e = f + c as u64;
            let i = self.covered.partition_point(|&(_, end)| end <= f);
            self.covered.get(i).is_none_or(|&(s, _)| s >= e)
        })
    }

    /// `ranges` split into what is not covered yet and what is (both as
    /// (first, count), in order).
    pub fn split(&self, ranges: &[(u64, u32)]) -> (Ranges, Ranges) {
        let (mut fresh, mut dup) = (Vec::new(), Vec::new());
        let push = |v: &mut Vec<(u64, u32)>, a: u64, b: u64| {
            if b > a {
                v.push((a, (b - a) as u32));
            }
        };
        for &(f, c) in ranges {
            let e = f + c as u64;
            let mut at = f;
            let i = self.covered.partition_point(|&(_, end)| end <= f);
            for &(s, end) in &self.covered[i..] {
                if s >= e {
                    break;
                }
                push(&mut fresh, at, s.max(at));
                push(&mut dup, s.max(at), end.min(e));
                at = end.min(e);
            }
            push(&mut fresh, at, e);
        }
        (fresh, dup)
    }

    /// Admits a partial's `ranges` (in order of `first`, overlapping where
    /// a relay added two copies): covers every photon not covered yet, and
    /// returns those and the copies of photons covered already (before, or
    /// by an earlier range of the same list), which the merge must take
    /// out. Nothing is covered when nothing is fresh.
    pub fn admit(&mut self, ranges: &[(u64, u32)]) -> (Ranges, Ranges) {
        let (mut fresh, mut dup) = (Vec::new(), Vec::new());
        for r in ranges {
            let (f, d) = self.split(std::slice::from_ref(r));
            let accepted = self.accept(&f);
            debug_assert!(accepted, "fresh ranges are not covered");
            fresh.extend(f);
            dup.extend(d);
        }
        (fresh, dup)
    }

    /// Covers `ranges` if none is covered yet; false (nothing changed) if
    /// any is.
    pub fn accept(&mut self, ranges: &[(u64, u32)]) -> bool {
        if !self.disjoint(ranges) {
            return false;
        }
        for &(f, c) in ranges {
            let i = self.covered.partition_point(|&(s, _)| s < f);
            self.covered.insert(i, (f, f + c as u64));
        }
        // Join neighbours, so the list stays short.
        let mut joined: Vec<(u64, u64)> = Vec::with_capacity(self.covered.len());
        for &(s, e) in &self.covered {
            match joined.last_mut() {
                Some(last) if last.1 == s => last.1 = e,
                _ => joined.push((s, e)),
            }
        }
        self.covered = joined;
        true
    }

    /// The photons of [0, total) not covered, as [start, end).
    pub fn missing(&self, total: u64) -> Vec<(u64, u64)> {
        let mut out = Vec::new();
        let mut at = 0;
        for &(s, e) in &self.covered {
            if s > at {
                out.push((at, s));
            }
            at = e;
        }
        if at < total {
            out.push((at, total));
        }
        out
    }
}

/// Photons `[start, end)` and the stripes (`PartialRequest.stripe`) that a
/// record names them in, once per record.
pub type HeldRange = ((u64, u64), Vec<usize>);

/// `records` (stripe, start, end) cut where any of them starts or ends:
/// every photon that some record holds is in exactly one piece, with the
/// stripes of all records that hold it (in increasing order, a stripe as
/// often as its records hold the photon); neighbours with the same
/// stripes are joined. Which stripes lack which photons, or hold which
/// twice, in as few ranges as there are.
pub fn pieces(records: &[(usize, u64, u64)]) -> Vec<HeldRange> {
    let mut cuts: Vec<u64> = records.iter().flat_map(|&(_, s, e)| [s, e]).collect();
    cuts.sort_unstable();
    cuts.dedup();
    let mut out: Vec<HeldRange> = Vec::new();
    for w in cuts.windows(2) {
        let (a, b) = (w[0], w[1]);
        let mut held: Vec<usize> = records
            .iter()
            .filter(|&&(_, s, e)| s <= a && b <= e)
            .map(|r| r.0)
            .collect();
        if held.is_empty() {
            continue;
        }
        held.sort_unstable();
        match out.last_mut() {
            Some(last) if last.0.1 == a && last.1 == held => last.0.1 = b,
            _ => out.push(((a, b), held)),
        }
    }
    out
}

/// One iteration's photon sums per region, dense, in units.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IterationSums {
    pub phi: Vec<[i128; 3]>,
    pub bias: Vec<[i128; 3]>,
    pub m: Vec<u64>,
}

/// The merge of partials: their per-region sums added, less those of
/// `minus` (photons a partial brought twice, traced again apart), in i128
/// (no number of i64 partials below 2^64 can overflow it). Integer
/// arithmetic, so the same bits for any order and grouping of the partials.
pub fn sum_partials<'a>(
    regions: usize,
    partials: impl IntoIterator<Item = &'a RegionSums>,
    minus: impl IntoIterator<Item = &'a RegionSums>,
) -> IterationSums {
    let mut s = IterationSums::default();
    sum_partials_into(&mut s, regions, partials, minus);
    s
}

/// [`sum_partials`] into `s`, whatever it held: its memory is used again
/// (27 MB at 512 x 512, whose pages a fresh allocation faults in every
/// iteration).
pub fn sum_partials_into<'a>(
    s: &mut IterationSums,
    regions: usize,
    partials: impl IntoIterator<Item = &'a RegionSums>,
    minus: impl IntoIterator<Item = &'a RegionSums>,
) {
    let signed = signed(partials, minus);
    s.phi.resize(regions, [0; 3]);
    s.bias.resize(regions, [0; 3]);
    s.m.resize(regions, 0);
    // Stripe by stripe on the rayon pool.
    const STRIPE: usize = 16384;
    s.phi
        .par_chunks_mut(STRIPE)
        .zip(s.bias.par_chunks_mut(STRIPE))
        .zip(s.m.par_chunks_mut(STRIPE))
        .enumerate()
        .for_each(|(k, ((phi, bias), m))| {
            sum_stripe((k * STRIPE) as u32, &signed, phi, bias, m);
        });
}

/// Each partial with the sign it is summed with: +1, or -1 for `minus`.
pub type Signed<'a> = (&'a RegionSums, i128);

/// `partials` and `minus`, signed.
pub fn signed<'a>(
    partials: impl IntoIterator<Item = &'a RegionSums>,
    minus: impl IntoIterator<Item = &'a RegionSums>,
) -> Vec<Signed<'a>> {
    partials
        .into_iter()
        .map(|p| (p, 1))
        .chain(minus.into_iter().map(|p| (p, -1)))
        .collect()
}

/// The sums of regions `[lo, lo + phi.len())` alone, into `phi`, `bias`
/// and `m` (whatever they held): the one body of every merge of partials.
/// Each partial's regions are increasing, so the stripe's entries of it
/// are one slice, found by bisection.
pub fn sum_stripe(
    lo: u32,
    signed: &[Signed<'_>],
    phi: &mut [[i128; 3]],
    bias: &mut [[i128; 3]],
    m: &mut [u64],
) {
    phi.fill([0; 3]);
    bias.fill([0; 3]);
    m.fill(0);
    let hi = lo + phi.len() as u32;
    for &(p, sign) in signed {
        let a = p.regions.partition_point(|&j| j < lo);
        let b = p.regions.partition_point(|&j| j < hi);
        for i in a..b {
            let j = (p.regions[i] - lo) as usize;
            m[j] = (m[j] as i128 + sign * p.m[i] as i128) as u64;
            for c in 0..3 {
                phi[j][c] += sign * p.phi[i][c] as i128;
                bias[j][c] += sign * p.bias[i][c] as i128;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// Per-region values split into partials by `owner`, as workers would.
    fn split(values: &[(u32, i64, i64)], owner: &[usize], parts: usize) -> Vec<RegionSums> {
        let mut dense =
            vec![std::collections::BTreeMap::<u32, ([i64; 3], u32, [i64; 3])>::new(); parts];
        for (i, &(j, phi, bias)) in values.iter().enumerate() {
            let e = dense[owner[i] % parts]
                .entry(j)
                .or_insert(([0; 3], 0, [0; 3]));
            e.0 = e.0.map(|v| v + phi);
            e.1 += 1;
            e.2 = e.2.map(|v| v + bias);
        }
        dense
            .into_iter()
            .map(|d| RegionSums {
                regions: d.keys().copied().collect(),
                phi: d.values().map(|v| v.0).collect(),
                m: d.values().map(|v| v.1).collect(),
                bias: d.values().map(|v| v.2).collect(),
            })
            .collect()
    }

    proptest! {
        /// Any split of the same deposits into partials, merged in any
        /// order, gives the same sums as one partial of them all.
        #[test]
        fn any_split_and_order_of_partials_gives_the_same_sums(
            values in prop::collection::vec((0u32..50, 0i64..1 << 40, -(1i64 << 40)..1 << 40), 1..400),
            owner_seed in prop::collection::vec(0usize..1000, 400),
            parts in 1usize..9,
            rotate in 0usize..9,
        ) {
            let whole = sum_partials(50, &split(&values, &vec![0; values.len()], 1), &[]);
            let mut partials = split(&values, &owner_seed[..values.len()], parts);
            partials.rotate_left(rotate % parts);
            partials.reverse();
            prop_assert_eq!(sum_partials(50, &partials, &[]), whole.clone());
            // A partial brought twice and taken out again changes nothing.
            let twice: Vec<RegionSums> = partials.iter().chain(&partials[..1]).cloned().collect();
            prop_assert_eq!(sum_partials(50, &twice, &partials[..1]), whole.clone());
            // Into a buffer that held another sum, of another size.
            let mut used = sum_partials(80, &twice, &[]);
            sum_partials_into(&mut used, 50, &partials, &[]);
            prop_assert_eq!(used, whole);
        }
    }

    #[test]
    fn pieces_name_the_stripes_of_every_photon() {
        assert_eq!(pieces(&[]), Vec::<HeldRange>::new());
        // Stripe 0 lacks [0, 100), stripe 1 [50, 100) and [200, 300).
        let got = pieces(&[(0, 0, 100), (1, 50, 100), (1, 200, 300)]);
        assert_eq!(
            got,
            vec![
                ((0, 50), vec![0]),
                ((50, 100), vec![0, 1]),
                ((200, 300), vec![1])
            ]
        );
        // Records that touch, with the same stripes, are one piece; a
        // stripe twice where two records hold the photons.
        let got = pieces(&[(2, 0, 10), (2, 10, 20), (2, 5, 15), (0, 0, 20)]);
        assert_eq!(
            got,
            vec![
                ((0, 5), vec![0, 2]),
                ((5, 15), vec![0, 2, 2]),
                ((15, 20), vec![0, 2])
            ]
        );
    }

    #[test]
    fn ranges_split_into_fresh_and_covered() {
        let mut c = Coverage::default();
        assert!(c.accept(&[(10, 10), (30, 10)]));
        let (fresh, dup) = c.split(&[(0, 15), (20, 5), (25, 20), (50, 5)]);
        assert_eq!(fresh, vec![(0, 10), (20, 5), (25, 5), (40, 5), (50, 5)]);
        assert_eq!(dup, vec![(10, 5), (30, 10)]);
        assert_eq!(c.split(&[(12, 3)]), (vec![], vec![(12, 3)]));
    }

    /// A relay's partial with two copies of a batch: one is fresh, the
    /// other is taken out, as is a copy of photons merged before.
    #[test]
    fn overlapping_ranges_of_one_partial_admit_one_copy() {
        let mut c = Coverage::default();
        assert!(c.accept(&[(0, 10)]));
        let (fresh, dup) = c.admit(&[(5, 10), (10, 5), (10, 10), (30, 5)]);
        assert_eq!(fresh, vec![(10, 5), (15, 5), (30, 5)]);
        assert_eq!(dup, vec![(5, 5), (10, 5), (10, 5)]);
        assert_eq!(c.missing(40), vec![(20, 30), (35, 40)]);
        // All covered: nothing admitted, nothing changes.
        assert_eq!(c.admit(&[(0, 5), (0, 5)]), (vec![], vec![(0, 5), (0, 5)]));
        assert_eq!(c.missing(40), vec![(20, 30), (35, 40)]);
    }

    #[test]
    fn coverage_holds_each_photon_once() {
        let mut c = Coverage::default();
        assert_eq!(c.missing(100), vec![(0, 100)]);
        assert!(c.accept(&[(10, 10), (50, 25)]));
        assert!(!c.accept(&[(0, 5), (19, 2)]), "overlaps [10, 20)");
        assert_eq!(c.missing(100), vec![(0, 10), (20, 50), (75, 100)]);
        assert!(c.accept(&[(0, 10), (20, 30)]));
        assert!(!c.disjoint(&[(74, 1)]));
        assert!(c.disjoint(&[(75, 25)]));
        assert_eq!(c.missing(100), vec![(75, 100)]);
        assert!(c.accept(&[(75, 25)]));
        assert_eq!(c.missing(100), vec![]);
        assert_eq!(c.covered, vec![(0, 100)]);
    }

    #[test]
    fn a_partial_of_another_iteration_or_with_bad_ranges_is_refused() {
        let a = RegionSums {
            regions: vec![1, 5],
            phi: vec![[1, 2, 3], [0, 0, 5]],
            m: vec![2, 1],
            bias: vec![[0; 3]; 2],
        };
        let ok = a.encode(3, &[(0, 50), (100, 50)]);
        let p = CheckedPartial::check(&ok, 3, 150, 10).unwrap();
        assert_eq!((p.ranges, p.arrays), (vec![(0, 50), (100, 50)], a.clone()));
        let e =
            |msg: pb::PhotonPartial| CheckedPartial::check(&msg, 3, 150, 10).unwrap_err().message;
        assert!(e(a.encode(4, &[(0, 1)])).contains("iteration 4"));
        assert!(e(a.encode(3, &[(100, 51)])).contains("past photon 150"));
        assert!(e(a.encode(3, &[(10, 5), (9, 5)])).contains("out of order"));
        // Overlaps are a relay's two copies of a batch, up to a bound.
        let twice = CheckedPartial::check(&a.encode(3, &[(10, 5), (12, 5)]), 3, 150, 10).unwrap();
        assert_eq!(twice.ranges, vec![(10, 5), (12, 5)]);
        let thrice = a.encode(3, &[(0, 150), (0, 150), (0, 1)]);
        assert!(e(thrice).contains("more than 2 copies"));
        assert!(e(a.encode(3, &[(10, 0)])).contains("empty"));
        assert!(e(a.encode(3, &[(u64::MAX, 2)])).contains("past photon"));
        assert!(e(a.encode(3, &[])).contains("no photons"));
        assert!(
            CheckedPartial::check(&a.encode(3, &[(0, 1)]), 3, 150, 5)
                .unwrap_err()
                .message
                .contains("outside")
        );
    }
}
