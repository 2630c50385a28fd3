//! Stochastic progressive photon mapping (Hachisuka & Jensen 2009) and
//! progressive photon mapping (Hachisuka, Ogaki & Jensen 2008), the
//! worker's half: the camera pass that makes visible points, their hash
//! grid, and photon batches whose per-region sums go to the worker's partial
//! of the iteration (`partial`). The statistics
//! and the radius reduction live on the coordinator.

pub mod adaptive;
mod camera;
mod delta_pixels;
mod grid;
pub mod kernel;
pub mod partial;
mod photon;

#[cfg(test)]
pub(crate) mod tests;
#[cfg(test)]
mod tests_adaptive;
#[cfg(test)]
mod tests_specular;

pub use crate::integrators::visible::VisiblePoint;
pub use camera::{
    camera_pass, camera_pass_masked, camera_pass_rows, chain_paths, gives_more_rays,
    sees_delta_first, sees_light,
};
pub use delta_pixels::DeltaPixels;
pub use grid::Grid;
pub use kernel::KernelWeights;
pub use partial::Partial;
pub use photon::{batch_bytes_bound, trace_batch};
/// The iteration's contract, as both sides declare it once.
pub use sppm_proto::iteration::{
    FluxUnit, FootprintRadius, IterationSettings, Kernel, MAX_SPECULAR_PATHS, RegionSums, Sequence,
};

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
