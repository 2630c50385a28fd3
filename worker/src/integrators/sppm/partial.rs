//! A worker's partial sums of one iteration's photon pass: per region the
//! kernel-weighted flux, the bias-weighted flux (both as i64 in a fixed
//! unit 2^exponent) and the photon count. Integers add exactly, so the
//! sums are the same bits whatever the grouping of the photons into
//! batches, threads, workers or relays and whatever order they come in:
//! nothing is sorted, every deposit is added where it lands.
//!
//! Overflow is detected on every add, never wrapped: a partial that
//! overflowed is refused when taken.

use glam::Vec3;
use rayon::prelude::*;
use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU32, Ordering::Relaxed};

/// One deposit: region, kernel-weighted flux, bias-weighted flux.
pub type Deposit = (u32, Vec3, Vec3);

/// The deposits of one batch, in the chunks that traced them.
pub type Deposits = Vec<Vec<Deposit>>;

/// The fixed-point unit 2^exponent of flux sums.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FixedPoint {
    pub exponent: i32,
}

impl FixedPoint {
    /// `x` in units, or `None` if not finite or |x| reaches 2^62 units
    /// (room for two such to add without overflow).
    #[inline]
    pub fn quantize(self, x: f32) -> Option<i64> {
        let v = (x as f64 * f64::powi(2.0, -self.exponent)).round();
        (v.abs() < 4.611_686_018_427_388e18).then_some(v as i64)
    }
}

/// Region sums taken out of a partial, sparse: only regions that received a
/// photon, in increasing order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Sums {
    pub regions: Vec<u32>,
    pub phi: Vec<[i64; 3]>,
    pub m: Vec<u32>,
    pub bias: Vec<[i64; 3]>,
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

/// Dense per-region accumulators, added to from any thread at once.
pub struct Partial {
    unit: FixedPoint,
    phi: Vec<[AtomicI64; 3]>,
    bias: Vec<[AtomicI64; 3]>,
    m: Vec<AtomicU32>,
    overflow: AtomicBool,
}

#[inline]
fn add_i64(a: &AtomicI64, v: i64) -> bool {
    a.fetch_add(v, Relaxed).checked_add(v).is_some()
}

impl Partial {
    pub fn new(regions: usize, unit: FixedPoint) -> Partial {
        let zero3 = || [AtomicI64::new(0), AtomicI64::new(0), AtomicI64::new(0)];
        Partial {
            unit,
            phi: (0..regions).map(|_| zero3()).collect(),
            bias: (0..regions).map(|_| zero3()).collect(),
            m: (0..regions).map(|_| AtomicU32::new(0)).collect(),
            overflow: AtomicBool::new(false),
        }
    }

    pub fn unit(&self) -> FixedPoint {
        self.unit
    }

    /// Adds one deposit; `false` (and the partial poisoned) if it did not fit.
    #[inline]
    pub fn add(&self, (j, phi, bias): Deposit) -> bool {
        let j = j as usize;
        let mut ok = self.m[j].fetch_add(1, Relaxed) != u32::MAX;
        for c in 0..3 {
            ok &= match (self.unit.quantize(phi[c]), self.unit.quantize(bias[c])) {
                (Some(p), Some(b)) => add_i64(&self.phi[j][c], p) & add_i64(&self.bias[j][c], b),
                _ => false,
            };
        }
        if !ok {
            self.overflow.store(true, Relaxed);
        }
        ok
    }

    /// Adds every deposit of a batch, its chunks in parallel.
    pub fn add_all(&self, deposits: &Deposits) {
        deposits.par_iter().for_each(|chunk| {
            for &d in chunk {
                self.add(d);
            }
        });
    }

    /// The sums so far, leaving the partial empty; `Err` (and empty) if
    /// anything overflowed. Not to be called while adds are under way.
    pub fn take(&self) -> Result<Sums, Overflow> {
        let mut s = Sums::default();
        for j in 0..self.m.len() {
            let m = self.m[j].swap(0, Relaxed);
            if m == 0 {
                continue;
            }
            s.regions.push(j as u32);
            s.m.push(m);
            s.phi
                .push([0, 1, 2].map(|c| self.phi[j][c].swap(0, Relaxed)));
            s.bias
                .push([0, 1, 2].map(|c| self.bias[j][c].swap(0, Relaxed)));
        }
        if self.overflow.swap(false, Relaxed) {
            return Err(Overflow {
                exponent: self.unit.exponent,
            });
        }
        Ok(s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn any_grouping_and_order_of_deposits_gives_the_same_sums() {
        let unit = FixedPoint { exponent: -32 };
        let mut rng = crate::sampling::Stream::new(7, crate::sampling::Purpose::Photon, 0, 0);
        let deposits: Vec<Deposit> = (0..5000)
            .map(|_| {
                let j = (rng.next_f32() * 37.0) as u32;
                let v = |r: &mut crate::sampling::Stream| {
                    Vec3::new(r.next_f32(), r.next_f32(), r.next_f32())
                        * 10f32.powi(-6 + (r.next_f32() * 8.0) as i32)
                };
                (j, v(&mut rng), v(&mut rng) - Vec3::splat(0.5))
            })
            .collect();
        let one = Partial::new(37, unit);
        one.add_all(&vec![deposits.clone()]);
        let whole = one.take().unwrap();
        // In reverse, in uneven chunks, over three partials summed after.
        let mut rev = deposits.clone();
        rev.reverse();
        let chunks: Deposits = rev.chunks(333).map(|c| c.to_vec()).collect();
        let parts: Vec<Partial> = (0..3).map(|_| Partial::new(37, unit)).collect();
        for (i, c) in chunks.into_iter().enumerate() {
            parts[i % 3].add_all(&vec![c]);
        }
        let mut phi = [[0i64; 3]; 37];
        let mut m = [0u32; 37];
        for p in &parts {
            let s = p.take().unwrap();
            for (k, &j) in s.regions.iter().enumerate() {
                m[j as usize] += s.m[k];
                let (sum, add) = (&mut phi[j as usize], s.phi[k]);
                *sum = [sum[0] + add[0], sum[1] + add[1], sum[2] + add[2]];
            }
        }
        for (k, &j) in whole.regions.iter().enumerate() {
            assert_eq!((m[j as usize], phi[j as usize]), (whole.m[k], whole.phi[k]));
        }
        // Taking empties it.
        assert_eq!(one.take().unwrap(), Sums::default());
    }

    #[test]
    fn overflow_is_detected_and_the_partial_refused() {
        let p = Partial::new(2, FixedPoint { exponent: -32 });
        // 2^29 W in one deposit is 2^61 units: two fit, four do not.
        let big = Vec3::splat(2f32.powi(29));
        assert!(p.add((1, big, Vec3::ZERO)));
        assert!(p.add((1, big, Vec3::ZERO)));
        assert!(p.add((1, big, Vec3::ZERO)));
        assert!(!p.add((1, big, Vec3::ZERO)));
        assert_eq!(p.take(), Err(Overflow { exponent: -32 }));
        // A non-finite deposit is refused too; the partial then starts afresh.
        assert!(!p.add((0, Vec3::splat(f32::NAN), Vec3::ZERO)));
        assert!(p.take().is_err());
        assert!(p.add((0, Vec3::ONE, Vec3::ZERO)));
        assert_eq!(p.take().unwrap().phi, vec![[1 << 32; 3]]);
    }
}
