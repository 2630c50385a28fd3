//! Adding partials on the way to the coordinator (the aggregation tree):
//! two checked partials' sums region by region, and their photon ranges.
//! Integers, so the sum is the same whichever worker adds which partial in
//! which order.

use crate::iteration::RegionSums;

/// Two partials could not be added; names what was wrong.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum AddError {
    #[error("region {0}: the sums overflow 64 bits")]
    Overflow(u32),
}

/// The ranges of two partials added together, in order of their first
/// photon. Ranges that overlap are kept, both: the sum holds those photons
/// twice (two workers of a subtree finished the same backed-up batch), and
/// the coordinator, which alone knows what it merged already, takes the
/// extra copy out. Dropping a child for it would lose all its photons.
pub fn merge_ranges(a: &[(u64, u32)], b: &[(u64, u32)]) -> Vec<(u64, u32)> {
    let mut all: Vec<(u64, u32)> = a.iter().chain(b).copied().collect();
    all.sort_unstable();
    all
}

impl RegionSums {
    /// The region-by-region sum of two partials (each with increasing
    /// regions, as `decode` checks), with checked adds.
    pub fn add(&self, other: &RegionSums) -> Result<RegionSums, AddError> {
        let (a, b) = (self, other);
        let n = a.regions.len() + b.regions.len();
        let mut s = RegionSums {
            regions: Vec::with_capacity(n),
            phi: Vec::with_capacity(n),
            m: Vec::with_capacity(n),
            bias: Vec::with_capacity(n),
        };
        let (mut i, mut j) = (0, 0);
        let rgb = |x: [i64; 3], y: [i64; 3], r: u32| -> Result<[i64; 3], AddError> {
            let mut out = [0; 3];
            for c in 0..3 {
                out[c] = x[c].checked_add(y[c]).ok_or(AddError::Overflow(r))?;
            }
            Ok(out)
        };
        while i < a.regions.len() || j < b.regions.len() {
            let (ra, rb) = (a.regions.get(i), b.regions.get(j));
            match (ra, rb) {
                (Some(&r), Some(&q)) if r == q => {
                    s.regions.push(r);
                    s.m.push(a.m[i].checked_add(b.m[j]).ok_or(AddError::Overflow(r))?);
                    s.phi.push(rgb(a.phi[i], b.phi[j], r)?);
                    s.bias.push(rgb(a.bias[i], b.bias[j], r)?);
                    (i, j) = (i + 1, j + 1);
                }
                (Some(&r), q) if q.is_none_or(|&q| r < q) => {
                    s.regions.push(r);
                    s.m.push(a.m[i]);
                    s.phi.push(a.phi[i]);
                    s.bias.push(a.bias[i]);
                    i += 1;
                }
                _ => {
                    s.regions.push(b.regions[j]);
                    s.m.push(b.m[j]);
                    s.phi.push(b.phi[j]);
                    s.bias.push(b.bias[j]);
                    j += 1;
                }
            }
        }
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn partial(entries: &[(u32, i64, u32)]) -> RegionSums {
        RegionSums {
            regions: entries.iter().map(|e| e.0).collect(),
            phi: entries
                .iter()
                .map(|e| [e.1, e.1.saturating_mul(2), 0])
                .collect(),
            m: entries.iter().map(|e| e.2).collect(),
            bias: entries.iter().map(|e| [-e.1, 0, e.1]).collect(),
        }
    }

    #[test]
    fn sums_interleave_and_add_where_regions_meet() {
        let a = partial(&[(1, 10, 1), (4, 5, 2), (9, 1, 1)]);
        let b = partial(&[(0, 3, 1), (4, 7, 3), (12, 2, 2)]);
        let want = partial(&[(0, 3, 1), (1, 10, 1), (4, 12, 5), (9, 1, 1), (12, 2, 2)]);
        assert_eq!(a.add(&b).unwrap(), want);
        assert_eq!(b.add(&a).unwrap(), want);
        assert_eq!(a.add(&RegionSums::default()).unwrap(), a);
        let big = partial(&[(4, i64::MAX, 1)]);
        assert_eq!(a.add(&big), Err(AddError::Overflow(4)));
    }

    #[test]
    fn ranges_join_in_order_and_overlaps_are_kept() {
        assert_eq!(
            merge_ranges(&[(0, 10), (30, 5)], &[(10, 20), (40, 1)]),
            vec![(0, 10), (10, 20), (30, 5), (40, 1)]
        );
        assert_eq!(merge_ranges(&[(0, 10)], &[(9, 2)]), vec![(0, 10), (9, 2)]);
        assert_eq!(merge_ranges(&[(5, 3)], &[(5, 3)]), vec![(5, 3), (5, 3)]);
    }
}
