//! A partial's per-region sums as they travel: varints, each encoder
//! beside its decoder (the layout is in the table of `codec`).
//!
//! Step 3 of an SPPM/PPM iteration: the partial on the wire (docs/design.md, "The iteration, step by step").

use super::CodecError;
use crate::iteration::RegionSums;
use crate::pb;

impl RegionSums {
    /// The message of iteration `iteration` covering `ranges` (first, count).
    pub fn encode(&self, iteration: u64, ranges: &[(u64, u32)]) -> pb::PhotonPartial {
        self.encode_part(0..self.regions.len(), iteration, ranges)
    }

    /// The message of the regions in `[lo, hi)` only (a stripe), as
    /// `self.stripe((lo, hi)).encode(..)` gives it, without the copy.
    pub fn encode_stripe(
        &self,
        (lo, hi): (u32, u32),
        iteration: u64,
        ranges: &[(u64, u32)],
    ) -> pb::PhotonPartial {
        let a = self.regions.partition_point(|&r| r < lo);
        let b = self.regions.partition_point(|&r| r < hi);
        self.encode_part(a..b, iteration, ranges)
    }

    /// The message of entries `part`.
    fn encode_part(
        &self,
        part: std::ops::Range<usize>,
        iteration: u64,
        ranges: &[(u64, u32)],
    ) -> pb::PhotonPartial {
        let (ids, m) = (&self.regions[part.clone()], &self.m[part.clone()]);
        let (phi, bias) = (&self.phi[part.clone()], &self.bias[part]);
        let n = ids.len();
        let rgb = |v: &[[i64; 3]], f: fn(i64) -> u64| {
            let mut out = Vec::with_capacity(n * 18);
            v.iter().flatten().for_each(|&x| put(&mut out, f(x)));
            out
        };
        let regions_and_m = || {
            let (mut regions, mut out_m) = (Vec::with_capacity(n * 2), Vec::with_capacity(n * 2));
            let mut next = 0u32;
            for i in 0..n {
                // (Increasing by construction; wrapped, a bad one would come
                // back outside the image.)
                put(&mut regions, ids[i].wrapping_sub(next) as u64);
                next = ids[i] + 1;
                put(&mut out_m, m[i] as u64);
            }
            (regions, out_m)
        };
        // A large part's three arrays on three threads (scoped, not rayon:
        // the worker encodes while its pool traces the next camera pass); a
        // stripe's on this one, the stripes being encoded at once.
        let (phi, bias, (regions, m)) = if n < 1 << 15 {
            let phi = rgb(phi, |v| v as u64);
            (phi, rgb(bias, zigzag), regions_and_m())
        } else {
            std::thread::scope(|scope| {
                let phi = scope.spawn(|| rgb(phi, |v| v as u64));
                let bias = scope.spawn(|| rgb(bias, zigzag));
                let rm = regions_and_m();
                let join = |h: std::thread::ScopedJoinHandle<Vec<u8>>| h.join().expect("no panic");
                (join(phi), join(bias), rm)
            })
        };
        pb::PhotonPartial {
            iteration,
            ranges: ranges
                .iter()
                .map(|&(first, count)| pb::PhotonRange { first, count })
                .collect(),
            regions: regions.into(),
            phi: phi.into(),
            m: m.into(),
            bias: bias.into(),
            seconds: 0.0,
            left_out: Vec::new(),
        }
    }

    /// The arrays of `msg`, checked against an image of `regions` regions.
    pub fn decode(msg: &pb::PhotonPartial, regions: usize) -> Result<RegionSums, CodecError> {
        Self::decode_stripe(msg, regions, (0, regions.min(u32::MAX as usize) as u32))
    }

    /// The regions in `[lo, hi)` only (a stripe, [`stripe_bounds`]).
    pub fn stripe(&self, (lo, hi): (u32, u32)) -> RegionSums {
        let a = self.regions.partition_point(|&r| r < lo);
        let b = self.regions.partition_point(|&r| r < hi);
        RegionSums {
            regions: self.regions[a..b].to_vec(),
            phi: self.phi[a..b].to_vec(),
            m: self.m[a..b].to_vec(),
            bias: self.bias[a..b].to_vec(),
        }
    }

    /// [`RegionSums::decode`] of a stripe's partial: every region must
    /// also lie in `[lo, hi)`.
    pub fn decode_stripe(
        msg: &pb::PhotonPartial,
        regions: usize,
        (lo, hi): (u32, u32),
    ) -> Result<RegionSums, CodecError> {
        const WHAT: &str = "photon partial";
        let entry = |index: usize, message: String| CodecError::Entry {
            what: WHAT,
            noun: "entry",
            index,
            message,
        };
        // Regions: gaps, each region past the last one's successor.
        let mut ids = Vec::with_capacity(msg.regions.len());
        let mut buf = &msg.regions[..];
        let mut next = 0u64;
        while !buf.is_empty() {
            let k = ids.len();
            let gap = take(&mut buf).ok_or_else(|| entry(k, "region: torn varint".into()))?;
            let j = next.saturating_add(gap);
            if j >= regions as u64 {
                return Err(entry(
                    k,
                    format!("names region {j}, outside the image's {regions} regions"),
                ));
            }
            if j < lo as u64 || j >= hi as u64 {
                return Err(entry(
                    k,
                    format!("names region {j}, outside its stripe [{lo}, {hi})"),
                ));
            }
            ids.push(j as u32);
            next = j + 1;
        }
        let n = ids.len();
        // `values` of the `per` a region `name` should hold for n regions,
        // with or without bytes left over.
        let miscount = |values: usize, per: usize, name: &str, left: bool| {
            entry(
                values / per,
                format!(
                    "{name}: {values} values{}, expected {} for {n} regions",
                    if left { " and bytes left over" } else { "" },
                    n * per
                ),
            )
        };
        // Varints into `per`-tuples of what `f` makes of each, in one pass.
        fn field<T: Copy + Default, const PER: usize>(
            bytes: &[u8],
            n: usize,
            f: impl Fn(u64) -> T,
            torn: impl Fn(usize) -> CodecError,
            miscount: impl Fn(usize, bool) -> CodecError,
        ) -> Result<Vec<[T; PER]>, CodecError> {
            let mut buf = bytes;
            let mut out = Vec::with_capacity(n);
            while !buf.is_empty() && out.len() < n {
                let mut v = [T::default(); PER];
                for (c, x) in v.iter_mut().enumerate() {
                    if buf.is_empty() {
                        return Err(miscount(out.len() * PER + c, false));
                    }
                    *x = f(take(&mut buf).ok_or_else(|| torn(out.len()))?);
                }
                out.push(v);
            }
            if out.len() != n || !buf.is_empty() {
                return Err(miscount(out.len() * PER, !buf.is_empty()));
            }
            Ok(out)
        }
        let torn = |name: &'static str| move |k: usize| entry(k, format!("{name}: torn varint"));
        let phi = || {
            let mis = |v, left| miscount(v, 3, "flux", left);
            // As u64 in an i64: a value past i64::MAX comes out negative.
            field::<i64, 3>(&msg.phi, n, |v| v as i64, torn("flux"), mis)
        };
        let bias = || {
            let mis = |v, left| miscount(v, 3, "bias", left);
            field::<i64, 3>(&msg.bias, n, unzigzag, torn("bias"), mis)
        };
        let m = || {
            let mis = |v, left| miscount(v, 1, "photon count", left);
            field::<u64, 1>(&msg.m, n, |v| v, torn("photon count"), mis)
        };
        // As in the encode: a large partial's three arrays on three
        // threads, a stripe's on this one (the stripes are decoded at once,
        // and three thread spawns a stripe cost more than they save).
        let (m64, phi, bias) = if n < 1 << 15 {
            let (phi, bias) = (phi(), bias());
            (m(), phi, bias)
        } else {
            std::thread::scope(|scope| {
                let phi = scope.spawn(phi);
                let bias = scope.spawn(bias);
                let m = m();
                let join = |h: std::thread::ScopedJoinHandle<_>| h.join().expect("no panic");
                (m, join(phi), join(bias))
            })
        };
        let (m64, phi, bias) = (m64?, phi?, bias?);
        let mut m = Vec::with_capacity(n);
        for (k, &[v]) in m64.iter().enumerate() {
            match u32::try_from(v) {
                Ok(v) if v > 0 => m.push(v),
                _ => return Err(entry(k, format!("region {} has photon count {v}", ids[k]))),
            }
        }
        if let Some(k) = phi.iter().flatten().position(|&v| v < 0) {
            let v = phi[k / 3][k % 3] as u64;
            return Err(entry(k / 3, format!("flux {v} is out of range")));
        }
        Ok(RegionSums {
            regions: ids,
            phi,
            m,
            bias,
        })
    }
}

/// Regions `[lo, hi)` of stripe `stripe` of `stripes` of an image of
/// `regions` regions (`PartialRequest.stripe`): stripe s holds
/// `[R s / S, R (s + 1) / S)`, so every region is in exactly one stripe.
/// `stripes` 0 or 1: all of them; `None` if `stripe` is not below it.
pub fn stripe_bounds(regions: usize, stripe: u32, stripes: u32) -> Option<(u32, u32)> {
    let r = regions as u64;
    match stripes {
        0 | 1 => (stripe == 0).then_some((0, regions as u32)),
        s if stripe < s => {
            let at = |k: u32| (r * k as u64 / s as u64) as u32;
            Some((at(stripe), at(stripe + 1)))
        }
        _ => None,
    }
}

/// Appends `v` as a LEB128 varint (protobuf's).
#[inline]
pub(super) fn put(out: &mut Vec<u8>, v: u64) {
    prost::encoding::encode_varint(v, out);
}

/// The next varint of `buf`, or `None` if torn or longer than ten bytes.
#[inline]
pub(super) fn take(buf: &mut &[u8]) -> Option<u64> {
    // prost's decoding, inlined (its call was 11% of the coordinator's
    // decode and merge): at most 10 bytes, the 10th at most 1, none torn.
    let b = *buf;
    let mut v = 0u64;
    for (i, &byte) in b.iter().take(10).enumerate() {
        v |= ((byte & 0x7f) as u64) << (7 * i);
        if byte < 0x80 {
            if i == 9 && byte > 1 {
                return None;
            }
            *buf = &b[i + 1..];
            return Some(v);
        }
    }
    None
}

#[inline]
pub(super) fn zigzag(v: i64) -> u64 {
    ((v << 1) ^ (v >> 63)) as u64
}

#[inline]
pub(super) fn unzigzag(v: u64) -> i64 {
    ((v >> 1) as i64) ^ -((v & 1) as i64)
}
