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
//! | partial | `PhotonPartial` | LEB128 varints: regions as gaps (each region minus the last one plus one), count (> 0), flux RGB (>= 0), bias RGB zigzagged, in the [`crate::iteration::FluxUnit`] of the iteration |
//! | photons | `StoredPhotons`, `PhotonMaps` | [`PHOTON_BYTES`] each: position f32 x3, power f32 x3, direction octahedral u16 x2 |
//! | irradiance records | `RecordBatch`, `RecordLevel` | [`RECORD_BYTES`] each: 28 f32 |

mod partial;
mod relay;
pub use partial::stripe_bounds;
pub use relay::{AddError, merge_ranges};
#[cfg(test)]
use {
    crate::pb,
    partial::{put, take, unzigzag, zigzag},
};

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
    #[error("{what}: value {value} at {index} is not finite")]
    NotFinite {
        what: &'static str,
        index: usize,
        value: f32,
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
    let v = unpack_len(b, what, len)?;
    match v
        .iter()
        .enumerate()
        .find(|(_, x)| !x.is_finite() || **x < 0.0)
    {
        Some((index, &value)) => Err(CodecError::Negative { what, index, value }),
        None => Ok(v),
    }
}

/// Exactly `len` f32 values, each finite (a denoiser's normals and depths,
/// which may be negative).
pub fn unpack_finite(b: &[u8], what: &'static str, len: usize) -> Result<Vec<f32>, CodecError> {
    let v = unpack_len(b, what, len)?;
    match v.iter().enumerate().find(|(_, x)| !x.is_finite()) {
        Some((index, &value)) => Err(CodecError::NotFinite { what, index, value }),
        None => Ok(v),
    }
}

/// Exactly `len` f32 values, whatever they are.
fn unpack_len(b: &[u8], what: &'static str, len: usize) -> Result<Vec<f32>, CodecError> {
    if b.len() != len * 4 {
        return Err(CodecError::Length {
            what,
            got: b.len(),
            want: len * 4,
        });
    }
    Ok(f32s(b).collect())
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
