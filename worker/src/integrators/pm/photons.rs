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

use crate::integrators::photon::walk;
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
    /// Flux of the photon as emitted alone (divide by the photons emitted);
    /// in a scene with shading normals, over |wi . ng| where it landed
    /// (`map::Query::shaded`).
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
    // Every bounce so far was specular (true at emission).
    let mut specular_only = true;
    let shaded = !scene.tri_ns.is_empty();
    walk(scene, &mut rng, max_depth, |hit| {
        let specular = hit.bsdf.is_delta() || hit.bsdf.is_glossy();

        // Store at a diffuse vertex, in the list its path so far says.
        if !specular && hit.beta.is_finite() {
            let photon = Photon {
                p: hit.sp.p,
                wi: hit.wo,
                power: if shaded {
                    hit.beta / hit.wo.dot(hit.sp.ng).abs()
                } else {
                    hit.beta
                },
            };
            match (hit.depth, specular_only) {
                (0, _) if global => out.direct.push(photon),
                (0, _) => {}
                (_, true) => out.caustic.push(photon),
                (_, false) if global => out.indirect.push(photon),
                _ => {}
            }
        }
        specular_only &= specular;
        // A photon that can no longer become a caustic one is of no use
        // to a caustic-only batch.
        global || specular
    });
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
