//! Stochastic progressive photon mapping (Hachisuka & Jensen 2009) and
//! progressive photon mapping (Hachisuka, Ogaki & Jensen 2008), the
//! worker's half: the camera pass that makes visible points, their hash
//! grid, and photon batches whose per-region sums go to the worker's partial
//! of the iteration (`partial`). The statistics
//! and the radius reduction live on the coordinator.

mod camera;
mod grid;
pub mod kernel;
pub mod partial;
mod photon;

#[cfg(test)]
pub(crate) mod tests;
#[cfg(test)]
mod tests_specular;

pub use crate::integrators::visible::VisiblePoint;
pub use camera::{camera_pass, sees_delta_first};
pub use grid::Grid;
pub use kernel::Kernel;
pub use partial::{FixedPoint, Partial, Sums};
pub use photon::{batch_bytes_bound, trace_batch};

/// What a worker needs to know of an iteration, with defaults.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SppmSettings {
    pub width: u32,
    pub height: u32,
    pub seed: u64,
    /// Largest number of scattering events of camera and photon paths; 0 = unbounded.
    pub max_depth: u32,
    /// Command-line lens overrides.
    pub lens: crate::scene::camera::Lens,
    /// The density-estimation kernel.
    pub kernel: Kernel,
    /// Where the photons' numbers come from.
    pub sampler: PhotonSampler,
    /// Each pixel's camera sample and first light sample from its own
    /// scrambled Sobol sequence over the iterations (`qmc::SobolPixel`),
    /// not from its iteration's streams.
    pub camera_sobol: bool,
    /// Camera paths whose direct light a pixel averages each iteration if
    /// its centre sees a mirror or glass first (1: the visible point's
    /// path alone); see `camera::specular_ld`.
    pub specular_paths: u32,
}

/// The most camera paths `SppmSettings::specular_paths` may ask for: the
/// further rays' streams are indexed by `pixel * 256 + ray`.
pub const MAX_SPECULAR_PATHS: u32 = 1 << 8;

/// Where a photon path draws its random numbers (`sampling::qmc`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum PhotonSampler {
    /// Its own hash stream, independent of every other photon's.
    #[default]
    Independent,
    /// Its first dimensions from an Owen-scrambled Sobol sequence, each
    /// 2^16 photons of an iteration one scramble.
    Sobol,
}

impl Default for SppmSettings {
    fn default() -> Self {
        SppmSettings {
            width: 512,
            height: 512,
            seed: 0,
            max_depth: 0,
            lens: Default::default(),
            kernel: Kernel::Smooth,
            sampler: PhotonSampler::Independent,
            camera_sobol: false,
            specular_paths: 1,
        }
    }
}

/// The initial radius of a region from its visible point's footprint
/// (docs/design.md, "The initial radius"): `scale` footprints, within
/// [max / 1024, max]; `max` where the footprint is not known.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FootprintRadius {
    pub scale: f32,
    pub max: f32,
}

impl FootprintRadius {
    /// The radius of a visible point of footprint `footprint` (0: unknown).
    #[inline]
    pub fn radius(&self, footprint: f32) -> f32 {
        let r = self.scale * footprint;
        if r > 0.0 && r.is_finite() {
            r.clamp(self.max / 1024.0, self.max)
        } else {
            self.max
        }
    }
}

/// Gives every region of `radii` that is 0 (not chosen yet) the radius of
/// its visible point's footprint. Returns the radii of regions `rows` (a
/// range of region indices) as traced, or nothing if none of them was 0:
/// what the coordinator learns the chosen radii from.
pub fn choose_radii(
    points: &[VisiblePoint],
    radii: &mut [f32],
    rule: FootprintRadius,
    rows: std::ops::Range<usize>,
) -> Vec<f32> {
    let unset_in_rows = radii[rows.clone()].contains(&0.0);
    if !radii.contains(&0.0) {
        return Vec::new();
    }
    for p in points {
        let r = &mut radii[p.pixel as usize];
        if *r == 0.0 {
            *r = rule.radius(p.footprint);
        }
    }
    if unset_in_rows {
        radii[rows].to_vec()
    } else {
        Vec::new()
    }
}

/// The visible points of one camera pass with their grid for given radii.
pub struct IterationPoints {
    pub points: std::sync::Arc<Vec<VisiblePoint>>,
    pub grid: Grid,
}

impl IterationPoints {
    /// Builds the grid of `points` with `radii[pixel]`.
    pub fn new(points: std::sync::Arc<Vec<VisiblePoint>>, radii: &[f32]) -> Self {
        let grid = Grid::build(&points, radii);
        IterationPoints { points, grid }
    }
}
