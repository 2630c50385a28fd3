//! The photon pass of classic photon mapping (Jensen 2001, ch. 5): photon
//! `k` comes from `(seed, 0, k)` alone, is emitted like SPPM's (lights
//! chosen in proportion to power, so all photons carry about the same
//! flux) and is stored at every diffuse vertex it reaches, including the
//! first. Where it is stored says which map it belongs to:
//!
//! - `direct`: the first hit (L D). In the global map only.
//! - `caustic`: after one or more specular bounces and nothing else
//!   (L S+ D). In both maps.
//! - `indirect`: after at least one diffuse bounce. In the global map only.
//!
//! "Specular" is what SPPM looks through: delta lobes and the narrow
//! glossy lobes of smooth metals (`Bsdf::is_glossy`); photons are never
//! stored there, since density estimation would blur a lobe that narrow.

use crate::integrators::shading_normal;
use crate::integrators::sppm::{emit, scatter};
use crate::sampling::{Purpose, Stream};
use crate::scene::Scene;
use glam::Vec3;
use rayon::prelude::*;

/// One stored photon.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Photon {
    pub p: Vec3,
    /// Unit direction towards where the photon came from.
    pub wi: Vec3,
    /// Flux of the photon as emitted alone (divide by the photons emitted).
    pub power: Vec3,
}

/// The photons of one batch, each list in photon order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StoredBatch {
    pub direct: Vec<Photon>,
    pub caustic: Vec<Photon>,
    pub indirect: Vec<Photon>,
}

/// Photons traced in sequence by one task (fixed, so the output order is).
const CHUNK: u64 = 512;

/// Traces photon `k` and stores it where it lands diffusely. With
/// `global` false only caustic photons are kept (the caustic map needs
/// more emitted photons than the global one).
fn trace(scene: &Scene, seed: u64, max_depth: u32, k: u64, global: bool, out: &mut StoredBatch) {
    let mut rng = Stream::new(seed, Purpose::PmPhoton, 0, k);
    let Some((mut o, mut d, mut beta, _)) = emit(scene, &mut rng) else {
        return;
    };
    if !(beta.max_element() > 0.0) || !beta.is_finite() {
        return;
    }
    let mut depth = 0u32;
    // Every bounce so far was specular (true at emission).
    let mut specular_only = true;
    while let Some(hit) = scene.accel.intersect(o, d, f32::INFINITY) {
        let sp = scene.surface(&hit);
        let mat = scene.material_of(hit.tri);
        let wo_world = -d;
        let bsdf = mat.bsdf(&scene.textures, sp.uv);
        let Some(n) = shading_normal(&bsdf, sp.ng, wo_world, mat.double_sided) else {
            break; // the back of a one-sided surface absorbs
        };
        let specular = bsdf.is_delta() || bsdf.is_glossy();

        // Store at a diffuse vertex, in the list its path so far says.
        if !specular && beta.is_finite() {
            let photon = Photon {
                p: sp.p,
                wi: wo_world,
                power: beta,
            };
            match (depth, specular_only) {
                (0, _) if global => out.direct.push(photon),
                (0, _) => {}
                (_, true) => out.caustic.push(photon),
                (_, false) if global => out.indirect.push(photon),
                _ => {}
            }
        }
        // A photon that can no longer become a caustic one is of no use
        // to a caustic-only batch.
        if !global && !specular {
            break;
        }
        depth += 1;
        if max_depth > 0 && depth >= max_depth {
            break;
        }
        let Some(next) = scatter(&bsdf, n, wo_world, &sp, beta, &mut rng) else {
            break;
        };
        (o, d, beta) = next;
        specular_only &= specular;
    }
}

/// Traces photons `[first, first + count)` and returns what they stored,
/// in photon order whatever the number of threads.
pub fn trace_map_batch(
    scene: &Scene,
    seed: u64,
    max_depth: u32,
    first: u64,
    count: u32,
    global: bool,
) -> StoredBatch {
    let end = first + count as u64;
    let chunks: Vec<u64> = (first..end).step_by(CHUNK as usize).collect();
    let parts: Vec<StoredBatch> = chunks
        .par_iter()
        .map(|&c| {
            let mut out = StoredBatch::default();
            for k in c..(c + CHUNK).min(end) {
                trace(scene, seed, max_depth, k, global, &mut out);
            }
            out
        })
        .collect();
    let mut all = StoredBatch::default();
    for p in parts {
        all.direct.extend(p.direct);
        all.caustic.extend(p.caustic);
        all.indirect.extend(p.indirect);
    }
    all
}

/// Bytes of one photon on the wire and in a map file: position and power
/// as f32 (12 + 12) and the direction octahedron-encoded in two u16 (4).
pub const PHOTON_BYTES: usize = 28;

/// Why photon bytes were refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PhotonDecodeError {
    #[error("{0} bytes is not a whole number of {PHOTON_BYTES}-byte photons")]
    Length(usize),
    #[error("photon {0} has a non-finite position or a negative or non-finite power")]
    Value(usize),
}

/// Octahedral encoding of a unit vector (Meyer et al. 2010), 16 bits a side.
fn oct_encode(w: Vec3) -> [u16; 2] {
    let l1 = w.x.abs() + w.y.abs() + w.z.abs();
    let (mut x, mut y) = (w.x / l1, w.y / l1);
    if w.z < 0.0 {
        let (ax, ay) = (x.abs(), y.abs());
        x = (1.0 - ay) * x.signum();
        y = (1.0 - ax) * y.signum();
    }
    let q = |v: f32| ((v.clamp(-1.0, 1.0) * 0.5 + 0.5) * 65535.0).round() as u16;
    [q(x), q(y)]
}

fn oct_decode(e: [u16; 2]) -> Vec3 {
    let x = e[0] as f32 / 65535.0 * 2.0 - 1.0;
    let y = e[1] as f32 / 65535.0 * 2.0 - 1.0;
    let z = 1.0 - x.abs() - y.abs();
    let t = (-z).max(0.0);
    let v = Vec3::new(
        x + if x >= 0.0 { -t } else { t },
        y + if y >= 0.0 { -t } else { t },
        z,
    );
    v.normalize_or(Vec3::Z)
}

/// Appends `photons` to `out`, little-endian.
pub fn encode(photons: &[Photon], out: &mut Vec<u8>) {
    out.reserve(photons.len() * PHOTON_BYTES);
    for ph in photons {
        for v in ph.p.to_array().iter().chain(ph.power.to_array().iter()) {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for v in oct_encode(ph.wi) {
            out.extend_from_slice(&v.to_le_bytes());
        }
    }
}

/// Reads photons back, refusing a torn or poisoned buffer.
pub fn decode(bytes: &[u8]) -> Result<Vec<Photon>, PhotonDecodeError> {
    if !bytes.len().is_multiple_of(PHOTON_BYTES) {
        return Err(PhotonDecodeError::Length(bytes.len()));
    }
    let f = |b: &[u8], i: usize| f32::from_le_bytes([b[i], b[i + 1], b[i + 2], b[i + 3]]);
    let u = |b: &[u8], i: usize| u16::from_le_bytes([b[i], b[i + 1]]);
    bytes
        .chunks_exact(PHOTON_BYTES)
        .enumerate()
        .map(|(i, b)| {
            let p = Vec3::new(f(b, 0), f(b, 4), f(b, 8));
            let power = Vec3::new(f(b, 12), f(b, 16), f(b, 20));
            if !p.is_finite() || !power.is_finite() || power.min_element() < 0.0 {
                return Err(PhotonDecodeError::Value(i));
            }
            let wi = oct_decode([u(b, 24), u(b, 26)]);
            Ok(Photon { p, wi, power })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn photons_survive_the_round_trip() {
        let mut rng = Stream::new(3, Purpose::PmPhoton, 0, 0);
        let photons: Vec<Photon> = (0..1000)
            .map(|_| Photon {
                p: Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 10.0 - 5.0,
                wi: crate::sampling::uniform_sphere(rng.next_2d()),
                power: Vec3::new(rng.next_f32(), rng.next_f32(), rng.next_f32()) * 3.0,
            })
            .collect();
        let mut bytes = Vec::new();
        encode(&photons, &mut bytes);
        assert_eq!(bytes.len(), 1000 * PHOTON_BYTES);
        let back = decode(&bytes).unwrap();
        for (a, b) in photons.iter().zip(&back) {
            assert_eq!(a.p, b.p);
            assert_eq!(a.power, b.power);
            // 16 bits a side: a few 1e-5 radians.
            assert!((a.wi - b.wi).length() < 1e-4, "{:?} {:?}", a.wi, b.wi);
        }
        for axis in [Vec3::X, -Vec3::X, Vec3::Y, -Vec3::Y, Vec3::Z, -Vec3::Z] {
            assert!((oct_decode(oct_encode(axis)) - axis).length() < 1e-4);
        }
    }

    #[test]
    fn torn_or_poisoned_bytes_are_refused() {
        let ph = Photon {
            p: Vec3::ONE,
            wi: Vec3::Z,
            power: Vec3::ONE,
        };
        let mut bytes = Vec::new();
        encode(&[ph, ph], &mut bytes);
        assert_eq!(
            decode(&bytes[..30]).unwrap_err(),
            PhotonDecodeError::Length(30)
        );
        bytes[PHOTON_BYTES + 12..PHOTON_BYTES + 16].copy_from_slice(&(-1f32).to_le_bytes());
        assert_eq!(decode(&bytes).unwrap_err(), PhotonDecodeError::Value(1));
    }
}
