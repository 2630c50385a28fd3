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
    /// 2^-exponent: units per watt.
    #[inline]
    pub fn scale(self) -> f64 {
        f64::powi(2.0, -self.exponent)
    }
}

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

/// Dense per-region accumulators. Plain integers, not atomics: a worker
/// adds a finished batch to its partial in one go, under the lock that
/// also orders it with a take (atomic adds from the tracing threads cost
/// some 7 locked instructions a deposit and would add a batch that is
/// cancelled half-way).
pub struct Partial {
    unit: FixedPoint,
    phi: Vec<[i64; 3]>,
    bias: Vec<[i64; 3]>,
    m: Vec<u32>,
    overflow: bool,
}

impl Partial {
    pub fn new(regions: usize, unit: FixedPoint) -> Partial {
        Partial {
            unit,
            phi: vec![[0; 3]; regions],
            bias: vec![[0; 3]; regions],
            m: vec![0; regions],
            overflow: false,
        }
    }

    pub fn unit(&self) -> FixedPoint {
        self.unit
    }

    /// Adds one deposit; `false` (and the partial poisoned) if it did not fit.
    #[inline]
    pub fn add(&mut self, d: Deposit) -> bool {
        self.add_scaled(d, self.unit.scale())
    }

    #[inline]
    fn add_scaled(&mut self, (j, phi, bias): Deposit, scale: f64) -> bool {
        let j = j as usize;
        let (m, sum, sum_b) = (&mut self.m[j], &mut self.phi[j], &mut self.bias[j]);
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
        self.overflow |= !ok;
        ok
    }

    /// Adds every deposit of a batch, on the calling thread (not the rayon
    /// pool: called from outside it while another batch traces there, its
    /// tasks would wait behind that whole batch; measured: a worker of one
    /// thread lost 30% of its photons/s that way).
    pub fn add_all(&mut self, deposits: &Deposits) {
        let scale = self.unit.scale();
        for chunk in deposits {
            for &d in chunk {
                self.add_scaled(d, scale);
            }
        }
    }

    /// The sums so far, leaving the partial empty; `Err` (and empty) if
    /// anything overflowed.
    pub fn take(&mut self) -> Result<Sums, Overflow> {
        let mut s = Sums::default();
        for j in 0..self.m.len() {
            let m = std::mem::take(&mut self.m[j]);
            if m == 0 {
                continue;
            }
            s.regions.push(j as u32);
            s.m.push(m);
            s.phi.push(std::mem::take(&mut self.phi[j]));
            s.bias.push(std::mem::take(&mut self.bias[j]));
        }
        if std::mem::take(&mut self.overflow) {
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
        let mut one = Partial::new(37, unit);
        one.add_all(&vec![deposits.clone()]);
        let whole = one.take().unwrap();
        // In reverse, in uneven chunks, over three partials summed after.
        let mut rev = deposits.clone();
        rev.reverse();
        let chunks: Deposits = rev.chunks(333).map(|c| c.to_vec()).collect();
        let mut parts: Vec<Partial> = (0..3).map(|_| Partial::new(37, unit)).collect();
        for (i, c) in chunks.into_iter().enumerate() {
            parts[i % 3].add_all(&vec![c]);
        }
        let mut phi = [[0i64; 3]; 37];
        let mut m = [0u32; 37];
        for p in &mut parts {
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
        let mut p = Partial::new(2, FixedPoint { exponent: -32 });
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
