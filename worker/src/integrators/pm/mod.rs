//! Classic two-pass photon mapping (Jensen 1996; "Realistic Image
//! Synthesis Using Photon Mapping", 2001), the worker's half:
//!
//! - [`photons`]: the photon pass in seeded batches, sorting each stored
//!   photon into the direct, caustic or indirect list, and the photons'
//!   compact wire form;
//! - [`map`]: a kd-tree photon map (kiddo) and the k-nearest radiance estimate;
//! - [`gather`]: final gathering over a stratified hemisphere;
//! - [`cache`]: the irradiance cache with gradients, made in levels;
//! - [`render`]: tiles: ray tracing to the first diffuse vertex, direct
//!   light by next-event estimation, caustics from the caustic map, the
//!   rest by final gathering (cached or not) or the global map directly.
//!
//! The coordinator gathers the batches into maps and sends them to every
//! worker once; the workers build the trees.

pub mod cache;
pub mod gather;
pub mod map;
pub mod photons;
pub mod render;

pub use map::{MapError, PhotonMap};
pub use photons::{Photon, StoredBatch, trace_map_batch};
pub use render::{render_tile, render_tile_until};

/// Which part of the radiance a render shows (all of it but for checks).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Term {
    #[default]
    All,
    /// Emission and next-event estimation.
    Direct,
    /// The caustic map's estimate at the first diffuse vertex.
    Caustic,
    /// Final gathering (or the global map with `direct`).
    Indirect,
}

/// Settings of a photon-mapping render, with their defaults.
#[derive(Clone, Copy, Debug)]
pub struct PmSettings {
    /// The image, its samples per pixel, the seed, the depth bound and the
    /// lens: the path tracer's, whose camera paths photon mapping shares.
    pub camera: crate::integrators::pt::PtSettings,
    /// Photons per radiance estimate.
    pub k: u32,
    /// Largest radius of an estimate (metres).
    pub max_radius: f32,
    /// Final-gather rays per visible point.
    pub final_gather: u32,
    /// Query the global map at the first diffuse vertex instead of
    /// gathering (Jensen's direct visualisation).
    pub direct: bool,
    /// Irradiance caching with Ward's a (smaller: more records).
    pub cache: Option<f32>,
    pub term: Term,
}

impl Default for PmSettings {
    fn default() -> Self {
        PmSettings {
            camera: crate::integrators::pt::PtSettings {
                spp: 4,
                ..Default::default()
            },
            k: 100,
            max_radius: 0.1,
            final_gather: 64,
            direct: false,
            cache: None,
            term: Term::All,
        }
    }
}

/// The maps a render queries.
pub struct Maps {
    /// Every photon stored: direct, caustic and indirect.
    pub global: PhotonMap,
    pub caustic: PhotonMap,
    /// The photons of the global map that were reflected diffusely at
    /// least once, for direct visualisation (whose first vertex already
    /// has its direct light and caustics); `None` unless asked for.
    pub indirect: Option<PhotonMap>,
}

impl Maps {
    pub fn memory_bytes(&self) -> usize {
        self.global.memory_bytes()
            + self.caustic.memory_bytes()
            + self.indirect.as_ref().map_or(0, |m| m.memory_bytes())
    }
}

#[cfg(test)]
mod tests;
