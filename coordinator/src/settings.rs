//! From the command line to each integrator's settings: shared by
//! `sppm render` and `sppm bench`, so a benchmark renders exactly what the
//! same flags would.

use crate::cli::{Integrator, KernelArg, PmTerm, RenderArgs};
use sppm_proto::pb;
use std::time::Duration;

/// A combination of flags that cannot be rendered.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct SettingsError(pub String);

/// The settings of a progressive render.
#[derive(Clone, Debug)]
pub struct ProgressiveSettings {
    /// PPM: the visible points of iteration 0 are kept for every iteration.
    pub ppm: bool,
    pub width: u32,
    pub height: u32,
    pub seed: u64,
    pub iterations: u64,
    pub photons_per_iteration: u64,
    /// Photons per batch: fixed, so the sums (and the image) do not depend
    /// on how many workers there are.
    pub batch: u32,
    pub time_limit: Option<Duration>,
    pub alpha: f64,
    pub initial_radius: f64,
    pub max_depth: u32,
    /// Lens overrides (aperture radius, focus distance).
    pub aperture_radius: Option<f32>,
    pub focus_distance: Option<f32>,
    /// Shutter interval (animation seconds) for motion blur.
    pub shutter: Option<(f64, f64)>,
    /// The disk kernel instead of the smooth one (no bias estimate).
    pub disk_kernel: bool,
}

/// The path tracer's tile request.
pub fn pt_request(args: &RenderArgs, hash: &[u8; 32], width: u32, height: u32) -> pb::TileRequest {
    pb::TileRequest {
        scene_hash: hash.to_vec().into(),
        integrator: pb::TileIntegrator::Pt as i32,
        width,
        height,
        spp: args.spp.unwrap_or(64),
        seed: args.seed,
        max_depth: args.max_depth,
        aperture_radius: args.aperture.map(|v| v as f32),
        focus_distance: args.focus_distance.map(|v| v as f32),
        ..Default::default()
    }
}

/// Classic photon mapping's run: maps, estimate, gathering, cache.
pub fn pm_run(
    args: &RenderArgs,
    hash: &[u8; 32],
    width: u32,
    height: u32,
    info: &pb::SceneInfo,
) -> crate::pm::PmRun {
    let max_radius = args
        .pm_max_radius
        .unwrap_or(info.scene_diameter.max(1e-30) / 20.0);
    let term = match args.pm_term {
        PmTerm::All => pb::PmTerm::All,
        PmTerm::Direct => pb::PmTerm::Direct,
        PmTerm::Caustic => pb::PmTerm::Caustic,
        PmTerm::Indirect => pb::PmTerm::Indirect,
    };
    crate::pm::PmRun {
        template: pb::TileRequest {
            integrator: pb::TileIntegrator::Pm as i32,
            spp: args.spp.unwrap_or(4),
            pm_k: args.pm_k,
            pm_max_radius: max_radius as f32,
            final_gather: args.final_gather,
            pm_direct: args.pm_direct,
            // The cache serves the indirect term only: not made for the others alone.
            irradiance_cache: args
                .irradiance_cache
                .filter(|_| matches!(term, pb::PmTerm::All | pb::PmTerm::Indirect))
                .map(|a| a as f32),
            pm_term: term as i32,
            // The camera's settings are the path tracer's.
            ..pt_request(args, hash, width, height)
        },
        global_photons: args.global_photons,
        caustic_photons: args.caustic_photons,
        batch: args.photon_batch,
        tile_size: args.tile_size,
    }
}

/// SPPM's or PPM's settings.
pub fn progressive(
    args: &RenderArgs,
    width: u32,
    height: u32,
    info: &pb::SceneInfo,
) -> Result<ProgressiveSettings, SettingsError> {
    Ok(ProgressiveSettings {
        ppm: args.integrator == Integrator::Ppm,
        width,
        height,
        seed: args.seed,
        iterations: args.iterations,
        photons_per_iteration: args
            .photons_per_iteration
            .unwrap_or(width as u64 * height as u64),
        batch: args.photon_batch,
        time_limit: args.time_limit.map(Duration::from_secs_f64),
        alpha: args.alpha,
        initial_radius: args
            .initial_radius
            .unwrap_or(4.0 * info.scene_diameter.max(1e-30) / width.max(height) as f64),
        max_depth: args.max_depth,
        aperture_radius: args.aperture.map(|v| v as f32),
        focus_distance: args.focus_distance.map(|v| v as f32),
        shutter: shutter_interval(&args.shutter)?,
        disk_kernel: args.kernel == KernelArg::Disk,
    })
}

/// `--shutter OPEN,CLOSE`, checked.
fn shutter_interval(v: &[f64]) -> Result<Option<(f64, f64)>, SettingsError> {
    match v {
        [] => Ok(None),
        [a, b] if a <= b => Ok(Some((*a, *b))),
        _ => Err(SettingsError(format!(
            "--shutter {v:?}: give OPEN,CLOSE with OPEN <= CLOSE"
        ))),
    }
}
