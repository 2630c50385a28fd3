//! The byte layout of every packed array on the wire, written once: each
//! encoder beside its decoder, each decoder checking sizes and values, so
//! nothing unchecked leaves this module. Everything is little-endian; a
//! partial's integers are varints (their high bytes are mostly zero).
//!
//! | array | where | layout |
//! | --- | --- | --- |
//! | radii | `IterationRequest.radii` | one f32 per region (pixel), row-major, finite and >= 0 |
//! | direct light | `IterationReply.ld` | RGB f32 per pixel of the rows asked, finite and >= 0 |
//! | radiance | `TileResult.rgb` | RGB f32 per pixel of the tile, finite and >= 0 |
//! | partial | `PhotonPartial` | LEB128 varints: regions as gaps (each region minus the last one plus one), count (> 0), flux RGB (>= 0), bias RGB zigzagged, in the [`FluxUnit`] of the iteration |
//! | photons | `StoredPhotons`, `PhotonMaps` | [`PHOTON_BYTES`] each: position f32 x3, power f32 x3, direction octahedral u16 x2 |
//! | irradiance records | `RecordBatch`, `RecordLevel` | [`RECORD_BYTES`] each: 28 f32 |

use crate::pb;

mod relay;
pub use relay::{AddError, merge_ranges};

/// Bytes of one photon: position and power as f32 (12 + 12) and the
/// direction octahedron-encoded in two u16 (4).
pub const PHOTON_BYTES: usize = 28;
/// Floats of one irradiance record: position, normal, irradiance (3 each),
/// radius, rotational and translational gradients (3 x 3 each).
pub const RECORD_FLOATS: usize = 28;
/// Bytes of one irradiance record.
pub const RECORD_BYTES: usize = RECORD_FLOATS * 4;
/// Levels of the irradiance cache (pixel strides 32, 16, 8, 4, 2, 1).
pub const CACHE_LEVELS: u32 = 6;

/// Why packed bytes were refused; the message names the array.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum CodecError {
    #[error("{what}: {got} bytes, expected {want}")]
    Length {
        what: &'static str,
        got: usize,
        want: usize,
    },
    #[error("{what}: {got} bytes is not a whole number of {unit}-byte entries")]
    Torn {
        what: &'static str,
        got: usize,
        unit: usize,
    },
    #[error("{what}: not a zstd frame of {want} bytes: {message}")]
    Compressed {
        what: &'static str,
        want: usize,
        message: String,
    },
    #[error("{what}: value {value} at {index} is not finite and non-negative")]
    Negative {
        what: &'static str,
        index: usize,
        value: f32,
    },
    #[error("{what}: {noun} {index} {message}")]
    Entry {
        what: &'static str,
        /// What one entry is: "photon", "record", "entry".
        noun: &'static str,
        index: usize,
        message: String,
    },
}

fn f32s(b: &[u8]) -> impl Iterator<Item = f32> + '_ {
    b.chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
}

/// f32 values, packed.
pub fn pack_f32(v: &[f32]) -> bytes::Bytes {
    let mut out = Vec::with_capacity(v.len() * 4);
    for x in v {
        out.extend_from_slice(&x.to_le_bytes());
    }
    out.into()
}

/// f32 values, packed and compressed (zstd, level 1). For what goes to
/// every worker alike, the radii: compressed once here, where gRPC's own
/// compression ran once per worker (some 10 ms each at 512²).
pub fn pack_f32_zstd(v: &[f32]) -> bytes::Bytes {
    let raw = pack_f32(v);
    // Compressing a buffer in memory only fails on allocation.
    zstd::bulk::compress(&raw, 1)
        .expect("zstd compresses a buffer in memory")
        .into()
}

/// As [`unpack_non_negative`], from [`pack_f32_zstd`]'s bytes; never
/// inflates past the `len` values asked for.
pub fn unpack_non_negative_zstd(
    b: &[u8],
    what: &'static str,
    len: usize,
) -> Result<Vec<f32>, CodecError> {
    let want = len * 4;
    let raw = zstd::bulk::decompress(b, want).map_err(|e| CodecError::Compressed {
        what,
        want,
        message: e.to_string(),
    })?;
    unpack_non_negative(&raw, what, len)
}

/// Exactly `len` f32 values, each finite and >= 0 (radii, direct light,
/// radiance).
pub fn unpack_non_negative(
    b: &[u8],
    what: &'static str,
    len: usize,
) -> Result<Vec<f32>, CodecError> {
    if b.len() != len * 4 {
        return Err(CodecError::Length {
            what,
            got: b.len(),
            want: len * 4,
        });
    }
    let v: Vec<f32> = f32s(b).collect();
    if let Some((index, &value)) = v
        .iter()
        .enumerate()
        .find(|(_, x)| !x.is_finite() || **x < 0.0)
    {
        return Err(CodecError::Negative { what, index, value });
    }
    Ok(v)
}

/// The fixed-point unit of the photon pass's sums: a deposit of flux x
/// counts `round(x / 2^exponent)` as an i64 (the worker's
/// `integrators::sppm::partial`), so sums are exact integers
/// and any grouping of the same photons (batches, threads, workers, relays)
/// gives the same bits. The unit is a power of two, so scaling is exact.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FluxUnit {
    pub exponent: i32,
}

/// Exponents a request may carry: 2^e and 2^-e are normal f64 far inside
/// their range.
pub const FLUX_EXPONENTS: std::ops::RangeInclusive<i32> = -300..=300;

/// Fraction bits below one photon's flux: with the unit at 2^-32 of the
/// lights' power, a region's i64 holds some 2^31 photons of full power per
/// partial (the smooth kernel weighs a photon at most 3.5) before it would
/// overflow, which is detected, never wrapped.
pub const FLUX_FRACTION_BITS: i32 = 32;

impl FluxUnit {
    /// The unit for lights of total power `light_power`: 2^-32 of the power
    /// rounded up to a power of two (2^-32 if there is no light).
    pub fn for_power(light_power: f64) -> FluxUnit {
        let e = if light_power.is_finite() && light_power > 0.0 {
            light_power.log2().ceil() as i32 - FLUX_FRACTION_BITS
        } else {
            -FLUX_FRACTION_BITS
        };
        FluxUnit {
            exponent: e.clamp(*FLUX_EXPONENTS.start(), *FLUX_EXPONENTS.end()),
        }
    }

    /// A sum of units as a number (rounded to f64 once, the same way
    /// whatever the order of the sum).
    #[inline]
    pub fn value(self, q: i128) -> f64 {
        // i128 -> f64 is a library call (13% of the coordinator's merge),
        // i64 -> f64 one instruction; both round to nearest, so a q that
        // fits an i64 gives the same bits either way.
        let x = match i64::try_from(q) {
            Ok(v) => v as f64,
            Err(_) => wide(q),
        };
        x * self.scale()
    }

    /// 2^exponent, exactly (a normal f64 for every exponent a request may
    /// carry), without `powi`'s library call.
    #[inline]
    pub fn scale(self) -> f64 {
        match self.exponent {
            e @ -1022..=1023 => f64::from_bits(((1023 + e) as u64) << 52),
            e => far_scale(e),
        }
    }
}

// Out of line, so the compiler cannot turn the branches above into both
// ways computed and one kept (it did: the library calls ran every time).
#[cold]
#[inline(never)]
fn wide(q: i128) -> f64 {
    q as f64
}

#[cold]
#[inline(never)]
fn far_scale(e: i32) -> f64 {
    f64::powi(2.0, e)
}

/// Per-region sums of the photon ranges of a partial, as they travel.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PartialArrays {
    /// Region (pixel) indices, strictly increasing.
    pub regions: Vec<u32>,
    /// Flux per region in units (RGB, >= 0).
    pub phi: Vec<[i64; 3]>,
    /// Photons per region (> 0).
    pub m: Vec<u32>,
    /// Bias-weighted flux per region in units (RGB, any sign).
    pub bias: Vec<[i64; 3]>,
}

impl PartialArrays {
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
    pub fn decode(msg: &pb::PhotonPartial, regions: usize) -> Result<PartialArrays, CodecError> {
        Self::decode_stripe(msg, regions, (0, regions.min(u32::MAX as usize) as u32))
    }

    /// The regions in `[lo, hi)` only (a stripe, [`stripe_bounds`]).
    pub fn stripe(&self, (lo, hi): (u32, u32)) -> PartialArrays {
        let a = self.regions.partition_point(|&r| r < lo);
        let b = self.regions.partition_point(|&r| r < hi);
        PartialArrays {
            regions: self.regions[a..b].to_vec(),
            phi: self.phi[a..b].to_vec(),
            m: self.m[a..b].to_vec(),
            bias: self.bias[a..b].to_vec(),
        }
    }

    /// [`PartialArrays::decode`] of a stripe's partial: every region must
    /// also lie in `[lo, hi)`.
    pub fn decode_stripe(
        msg: &pb::PhotonPartial,
        regions: usize,
        (lo, hi): (u32, u32),
    ) -> Result<PartialArrays, CodecError> {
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
        Ok(PartialArrays {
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
fn put(out: &mut Vec<u8>, v: u64) {
    prost::encoding::encode_varint(v, out);
}

/// The next varint of `buf`, or `None` if torn or longer than ten bytes.
#[inline]
fn take(buf: &mut &[u8]) -> Option<u64> {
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
fn zigzag(v: i64) -> u64 {
    ((v << 1) ^ (v >> 63)) as u64
}

#[inline]
fn unzigzag(v: u64) -> i64 {
    ((v >> 1) as i64) ^ -((v & 1) as i64)
}

/// A photon as it travels: position, power (RGB) and the unit direction
/// it arrived from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WirePhoton {
    pub position: [f32; 3],
    pub power: [f32; 3],
    pub direction: [f32; 3],
}

/// Octahedral encoding of a unit vector (Meyer et al. 2010), 16 bits a side.
fn oct_encode(w: [f32; 3]) -> [u16; 2] {
    let l1 = w[0].abs() + w[1].abs() + w[2].abs();
    let (mut x, mut y) = (w[0] / l1, w[1] / l1);
    if w[2] < 0.0 {
        let (ax, ay) = (x.abs(), y.abs());
        x = (1.0 - ay) * x.signum();
        y = (1.0 - ax) * y.signum();
    }
    let q = |v: f32| ((v.clamp(-1.0, 1.0) * 0.5 + 0.5) * 65535.0).round() as u16;
    [q(x), q(y)]
}

fn oct_decode(e: [u16; 2]) -> [f32; 3] {
    let x = e[0] as f32 / 65535.0 * 2.0 - 1.0;
    let y = e[1] as f32 / 65535.0 * 2.0 - 1.0;
    let z = 1.0 - x.abs() - y.abs();
    let t = (-z).max(0.0);
    let v = [
        x + if x >= 0.0 { -t } else { t },
        y + if y >= 0.0 { -t } else { t },
        z,
    ];
    // As glam's `normalize_or(Z)`, to the bit: times the reciprocal length.
    let recip = 1.0 / (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if recip.is_finite() && recip > 0.0 {
        v.map(|c| c * recip)
    } else {
        [0.0, 0.0, 1.0]
    }
}

/// Appends `photons` to `out`.
pub fn pack_photons(photons: &[WirePhoton], out: &mut Vec<u8>) {
    out.reserve(photons.len() * PHOTON_BYTES);
    for ph in photons {
        for v in ph.position.iter().chain(&ph.power) {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for v in oct_encode(ph.direction) {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
}

/// How many entries of `unit` bytes `b` holds, or why it is torn.
pub fn entries(b: &[u8], unit: usize, what: &'static str) -> Result<usize, CodecError> {
    if !b.len().is_multiple_of(unit) {
        return Err(CodecError::Torn {
            what,
            got: b.len(),
            unit,
        });
    }
    Ok(b.len() / unit)
}

/// Reads photons back, refusing a torn buffer, a non-finite position and a
/// negative or non-finite power.
pub fn unpack_photons(b: &[u8], what: &'static str) -> Result<Vec<WirePhoton>, CodecError> {
    entries(b, PHOTON_BYTES, what)?;
    let u = |b: &[u8], i: usize| u16::from_le_bytes([b[i], b[i + 1]]);
    b.chunks_exact(PHOTON_BYTES)
        .enumerate()
        .map(|(index, c)| {
            let f: Vec<f32> = f32s(&c[..24]).collect();
            let (position, power) = ([f[0], f[1], f[2]], [f[3], f[4], f[5]]);
            if !f.iter().all(|v| v.is_finite()) || power.iter().any(|v| *v < 0.0) {
                return Err(CodecError::Entry {
                    what,
                    noun: "photon",
                    index,
                    message: "has a non-finite position or a negative or non-finite power".into(),
                });
            }
            Ok(WirePhoton {
                position,
                power,
                direction: oct_decode([u(c, 24), u(c, 26)]),
            })
        })
        .collect()
}

/// An irradiance record as it travels.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WireRecord {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    /// Irradiance (RGB).
    pub irradiance: [f32; 3],
    /// Validity radius.
    pub radius: f32,
    /// Rotational, then translational gradient of each channel.
    pub rotational: [[f32; 3]; 3],
    pub translational: [[f32; 3]; 3],
}

/// Appends `records` to `out`.
pub fn pack_records(records: &[WireRecord], out: &mut Vec<u8>) {
    out.reserve(records.len() * RECORD_BYTES);
    for r in records {
        let head = r.position.iter().chain(&r.normal).chain(&r.irradiance);
        let gradients = r.rotational.iter().chain(&r.translational).flatten();
        for x in head.chain(std::iter::once(&r.radius)).chain(gradients) {
            out.extend_from_slice(&x.to_le_bytes());
        }
    }
}

/// Reads records back, refusing a torn buffer, non-finite values, negative
/// irradiance, a radius <= 0 and a normal that is not unit.
pub fn unpack_records(b: &[u8], what: &'static str) -> Result<Vec<WireRecord>, CodecError> {
    entries(b, RECORD_BYTES, what)?;
    b.chunks_exact(RECORD_BYTES)
        .enumerate()
        .map(|(index, c)| {
            let f: Vec<f32> = f32s(c).collect();
            let v = |o: usize| [f[o], f[o + 1], f[o + 2]];
            let r = WireRecord {
                position: v(0),
                normal: v(3),
                irradiance: v(6),
                radius: f[9],
                rotational: [v(10), v(13), v(16)],
                translational: [v(19), v(22), v(25)],
            };
            let n = r.normal;
            let unit = ((n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() - 1.0).abs() < 1e-3;
            let ok = f.iter().all(|x| x.is_finite())
                && r.irradiance.iter().all(|e| *e >= 0.0)
                && r.radius > 0.0
                && unit;
            if ok {
                Ok(r)
            } else {
                Err(CodecError::Entry {
                    what,
                    noun: "record",
                    index,
                    message: "has a non-finite value, a negative irradiance, a radius <= 0 or a normal that is not unit".into(),
                })
            }
        })
        .collect()
}

#[cfg(test)]
mod tests;
