//! From the command line to each integrator's settings: shared by
//! `sppm render` and `sppm bench`, so a benchmark renders exactly what the
//! same flags would.
//!
//! Step 0 of an SPPM/PPM iteration: the render's settings, once (docs/design.md, "The iteration, step by step").

use crate::cli::{FromScene, Integrator, PmTerm, RenderArgs, iteration_settings};
use sppm_proto::iteration::{IterationSettings, Kernel};
use sppm_proto::pb;
use std::time::Duration;

// The defaults that depend on the integrator or the scene; every other
// default is on its flag in `cli`, shown by `--help`.

/// Image width without `--width` or `--height`.
pub const WIDTH: u32 = 512;
/// Samples per pixel of the path tracer and of photon mapping.
pub const PT_SPP: u32 = 64;
pub const PM_SPP: u32 = 4;
/// PPM's regions by default (`--ppm-samples` unset): the most of 16, 9, 4
/// and 1 samples a pixel within this many regions. Measured (benches/HISTORY.md,
/// "PPM that converges"): at 256 x 256, 16 samples gave the least error at
/// 60 and 120 s on both scenes, 4 and 1 more; at 512 x 512, 16 samples held
/// 1.6 GB in the coordinator and 3.9 GB in the worker, 24 s an iteration.
pub const PPM_DEFAULT_REGIONS: u64 = 1 << 20;

/// PPM's eye rays a pixel when `--ppm-samples` is not given.
pub fn default_ppm_samples(width: u32, height: u32) -> u32 {
    let pixels = width as u64 * height as u64;
    [16, 9, 4]
        .into_iter()
        .find(|&k| pixels * k <= PPM_DEFAULT_REGIONS)
        .unwrap_or(1) as u32
}

/// SPPM's largest initial radius in regions of the scene's diagonal (the
/// diagonal over the regions' larger side: the image's, times PPM's
/// strata), so a scene at any scale renders alike; the radius of a region
/// whose footprint is not known. It was the initial radius of every
/// region before the footprints chose them.
pub const INITIAL_RADIUS_FOOTPRINTS: f64 = 4.0;
/// The most regions along a side of the grid: a worker's largest image.
pub const MAX_REGION_SIDE: u32 = sppm_proto::MAX_SIDE;
/// The most pixels an image has, and the most regions an SPPM/PPM grid
/// has (shared with the workers, which refuse larger requests). The
/// coordinator holds some 380 bytes a region and a worker some 930
/// (benches/HISTORY.md, PPM at 512 x 512 with 16 strata), so 2^25 regions are
/// about 13 GB and 31 GB; 65536 x 65536 aborted on an allocation of 160 GB.
pub use sppm_proto::MAX_PIXELS;
/// The most photon jobs an iteration is cut into (`--photons-per-iteration`
/// over `--photon-batch`): each is a call and a slot in the job queue, and
/// 2^40 photons in jobs of 1 aborted on 16 TB.
pub const MAX_JOBS: u64 = 1 << 20;
/// The fewest photons a job gets by default (SPPM/PPM, `sppm::run::job_photons`),
/// and photon mapping's batch.
pub const MIN_JOB_PHOTONS: u64 = 16384;
/// SPPM/PPM iterations without `--iterations`, `--time-limit` or
/// `--target-error`.
pub const DEFAULT_ITERATIONS: u64 = 64;
/// Photon mapping's largest estimate radius, as a share of the diagonal.
pub const PM_MAX_RADIUS_SHARE: f64 = 1.0 / 20.0;

/// A combination of flags that cannot be rendered.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct SettingsError(pub String);

/// An image of `width` x `height` pixels, refused past [`MAX_PIXELS`].
pub fn check_pixels(width: u32, height: u32) -> Result<(), SettingsError> {
    let pixels = width as u64 * height as u64;
    if pixels > MAX_PIXELS {
        return Err(SettingsError(format!(
            "--width {width} --height {height}: {pixels} pixels is more than the {MAX_PIXELS} (2^25) an image may have"
        )));
    }
    Ok(())
}

/// The iterations a render runs to: `--iterations`, or else as many as a
/// time limit or an error target given alone take, or else
/// [`DEFAULT_ITERATIONS`].
pub fn iterations(args: &RenderArgs) -> u64 {
    let p = &args.progressive;
    match (
        p.iterations,
        p.time_limit.is_some() || p.target_error.is_some(),
    ) {
        (Some(n), _) => n,
        (None, true) => u64::MAX,
        (None, false) => DEFAULT_ITERATIONS,
    }
}

/// The settings of a progressive render.
#[derive(Clone, Debug)]
pub struct ProgressiveSettings {
    /// PPM: the visible points of iteration 0 are kept for every iteration.
    pub ppm: bool,
    /// Regions a pixel along each side (PPM's strata: `--ppm-samples` is
    /// its square; SPPM 1). The image is the mean of a pixel's regions;
    /// the regions' grid is `iteration.width` x `iteration.height`.
    pub strata: u32,
    pub iterations: u64,
    pub photons_per_iteration: u64,
    /// Photons per job handed to a worker: the grain of the scheduling,
    /// not part of the image (the sums are exact integers); `None`: as
    /// many as `sppm::run::job_photons` gives for the live workers.
    pub batch: Option<u32>,
    /// Partials added up on the way (`cluster::tree`): each relay takes at
    /// most `fan_in`, the coordinator at most `coordinator_fan_in`; not
    /// part of the image either.
    pub fan_in: u32,
    pub coordinator_fan_in: u32,
    /// With a tree, each partial comes up in this many stripes of regions,
    /// each up a tree of its own (`cluster::tree::striped`); 1: whole.
    pub take_stripes: u32,
    /// Who traces the visible points (`sppm::share::Rule`); not part of
    /// the image either.
    pub camera_pass: crate::cli::CameraPass,
    pub time_limit: Option<Duration>,
    pub alpha: f64,
    /// Steps of the radius reduction an iteration counts for
    /// ([`radius_steps`], `sppm::merge`).
    pub radius_steps: u32,
    /// Every region's initial radius (m), or with footprints
    /// (`iteration.footprint`) the largest, and the radius of a region
    /// whose footprint is not known.
    pub initial_radius: f64,
    /// What every iteration is traced with, as the workers receive it.
    pub iteration: IterationSettings,
    /// `--photon-sampler auto`: the chains iterations 1 on are traced with
    /// if iteration 0's probe chooses them (`sppm::sampler`).
    pub auto_chains: Option<sppm_proto::iteration::PhotonChains>,
}

/// The path tracer's tile request.
pub fn pt_request(args: &RenderArgs, hash: &[u8; 32], width: u32, height: u32) -> pb::TileRequest {
    pb::TileRequest {
        scene_hash: hash.to_vec().into(),
        integrator: pb::TileIntegrator::Pt as i32,
        width,
        height,
        spp: args.tiled.spp.unwrap_or(PT_SPP),
        seed: args.camera.seed,
        max_depth: args.camera.max_depth,
        aperture_radius: args.camera.aperture.map(|v| v as f32),
        focus_distance: args.camera.focus_distance.map(|v| v as f32),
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
        .pm
        .pm_max_radius
        .unwrap_or(info.scene_diameter.max(1e-30) * PM_MAX_RADIUS_SHARE);
    let term = match args.pm.pm_term {
        PmTerm::All => pb::PmTerm::All,
        PmTerm::Direct => pb::PmTerm::Direct,
        PmTerm::Caustic => pb::PmTerm::Caustic,
        PmTerm::Indirect => pb::PmTerm::Indirect,
    };
    crate::pm::PmRun {
        template: pb::TileRequest {
            integrator: pb::TileIntegrator::Pm as i32,
            spp: args.tiled.spp.unwrap_or(PM_SPP),
            pm_k: args.pm.pm_k,
            pm_max_radius: max_radius as f32,
            final_gather: args.pm.final_gather,
            pm_direct: args.pm.pm_direct,
            // The cache serves the indirect term only: not made for the others alone.
            irradiance_cache: args
                .pm
                .irradiance_cache
                .filter(|_| matches!(term, pb::PmTerm::All | pb::PmTerm::Indirect))
                .map(|a| a as f32),
            pm_term: term as i32,
            // The camera's settings are the path tracer's.
            ..pt_request(args, hash, width, height)
        },
        global_photons: args.pm.global_photons,
        caustic_photons: args.pm.caustic_photons,
        batch: args.photon_batch.unwrap_or(MIN_JOB_PHOTONS as u32),
        tile_size: args.tiled.tile_size,
    }
}

/// SPPM's or PPM's settings.
pub fn progressive(
    args: &RenderArgs,
    width: u32,
    height: u32,
    info: &pb::SceneInfo,
) -> Result<ProgressiveSettings, SettingsError> {
    let ppm = args.integrator == Integrator::Ppm;
    let samples = match (ppm, args.progressive.ppm_samples) {
        (true, k) => k.unwrap_or_else(|| default_ppm_samples(width, height)),
        (false, None) => 1,
        (false, Some(_)) => {
            return Err(SettingsError(
                "--ppm-samples is for --integrator ppm (SPPM traces new eye rays every iteration)"
                    .into(),
            ));
        }
    };
    let strata = samples.isqrt().max(1);
    let side = |v: u32, flag: &str| {
        v.checked_mul(strata)
            .filter(|&r| r <= MAX_REGION_SIDE)
            .ok_or_else(|| {
                SettingsError(format!(
                    "{flag} {v} with --ppm-samples {samples}: {v} x {strata} regions a side is more than {MAX_REGION_SIDE}"
                ))
            })
    };
    let (region_width, region_height) = (side(width, "--width")?, side(height, "--height")?);
    let regions = region_width as u64 * region_height as u64;
    if regions > MAX_PIXELS {
        return Err(SettingsError(format!(
            "--width {width} --height {height} with --ppm-samples {samples}: {regions} regions is more than the {MAX_PIXELS} (2^25) a render may have"
        )));
    }
    let photons_per_iteration = args
        .progressive
        .photons_per_iteration
        .unwrap_or(width as u64 * height as u64 * samples as u64);
    if let Some(batch) = args.photon_batch
        && photons_per_iteration.div_ceil(batch as u64) > MAX_JOBS
    {
        return Err(SettingsError(format!(
            "--photons-per-iteration {photons_per_iteration} with --photon-batch {batch}: {} jobs an iteration is more than {MAX_JOBS} (2^20); give a larger batch",
            photons_per_iteration.div_ceil(batch as u64)
        )));
    }
    // In footprints of a region, not of a pixel: PPM's strata share a
    // pixel's photons, and a radius of the pixel's would put every
    // deposit in `samples` times as many disks.
    let initial_radius = args.progressive.initial_radius.unwrap_or(
        INITIAL_RADIUS_FOOTPRINTS * info.scene_diameter.max(1e-30)
            / (width.max(height) as f64 * strata as f64),
    );
    if let (Some(j), Some(k)) = (args.progressive.eye_points, args.progressive.eye_rays)
        && j > k
    {
        return Err(SettingsError(format!(
            "--eye-points {j} is more than --eye-rays {k}: the points are those rays'"
        )));
    }
    let radius_steps = radius_steps(
        photons_per_iteration,
        args.progressive.radius_photons.unwrap_or(regions),
    );
    let at = FromScene {
        width: region_width,
        height: region_height,
        strata,
        initial_radius,
        shutter: shutter_interval(&args.camera.shutter)?,
        light_power: info.light_power,
        radius_steps,
        photons: photons_per_iteration,
    };
    Ok(ProgressiveSettings {
        ppm,
        strata,
        iterations: iterations(args),
        photons_per_iteration,
        batch: args.photon_batch,
        fan_in: args.fan_in,
        coordinator_fan_in: args.coordinator_fan_in,
        take_stripes: args.take_stripes,
        camera_pass: args.camera_pass,
        time_limit: args.progressive.time_limit.map(Duration::from_secs_f64),
        alpha: args.progressive.alpha,
        radius_steps,
        initial_radius,
        iteration: iteration_settings(&args.camera, &args.progressive, at),
        auto_chains: (args.progressive.photon_sampler == crate::cli::PhotonSamplerArg::Auto)
            .then(|| crate::cli::photon_chains(&args.progressive, photons_per_iteration)),
    })
}

impl ProgressiveSettings {
    /// The disk kernel: no bias estimate, so no error bound.
    pub fn disk_kernel(&self) -> bool {
        self.iteration.kernel == Kernel::Disk
    }

    /// Every region's statistics before the first iteration.
    pub fn fresh_regions(&self) -> crate::sppm::Regions {
        crate::sppm::Regions::new(
            self.iteration.width,
            self.iteration.height,
            self.first_radius(),
            self.alpha,
        )
        .with_strata(self.strata)
        .with_schedule(self.radius_steps, self.iteration.eye_points)
    }

    /// The radius every region starts with: `initial_radius`, or 0 (not
    /// chosen yet) where the footprints choose.
    pub fn first_radius(&self) -> f64 {
        match self.iteration.footprint {
            Some(_) => 0.0,
            None => self.initial_radius,
        }
    }
}

/// Steps of the radius reduction an iteration of `photons` counts for,
/// with `per_step` photons a step (`--radius-photons`): the nearest whole
/// number, at least 1 and at most `sppm::MAX_RADIUS_STEPS`.
pub fn radius_steps(photons: u64, per_step: u64) -> u32 {
    let steps = (photons as f64 / per_step.max(1) as f64).round();
    steps.clamp(1.0, crate::sppm::MAX_RADIUS_STEPS as f64) as u32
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

/// Image size from the command line and the camera's aspect ratio.
pub fn resolution(width: Option<u32>, height: Option<u32>, aspect: f32) -> (u32, u32) {
    let aspect = if aspect.is_finite() && aspect > 0.0 {
        aspect as f64
    } else {
        1.0
    };
    let clamp = |v: f64| (v.round() as u32).clamp(1, 65536);
    match (width, height) {
        (Some(w), Some(h)) => (w, h),
        (Some(w), None) => (w, clamp(w as f64 / aspect)),
        (None, Some(h)) => (clamp(h as f64 * aspect), h),
        (None, None) => (WIDTH, clamp(WIDTH as f64 / aspect)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ppm_s_default_samples_keep_the_regions_within_the_budget() {
        assert_eq!(default_ppm_samples(256, 256), 16);
        assert_eq!(default_ppm_samples(300, 300), 9);
        assert_eq!(default_ppm_samples(512, 512), 4);
        assert_eq!(default_ppm_samples(700, 700), 1);
        assert_eq!(default_ppm_samples(65536, 65536), 1);
    }

    /// A time limit or an error target given alone is what the render runs
    /// to; `--iterations` bounds it; with none of them, 64 iterations.
    #[test]
    fn a_budget_or_a_target_alone_is_what_the_render_runs_to() {
        use clap::Parser;
        let iterations = |flags: &[&str]| {
            let argv = ["sppm", "render", "s.gltf", "--out", "x.exr"];
            let cli = crate::cli::Cli::try_parse_from(argv.iter().chain(flags)).unwrap();
            match cli.command {
                crate::cli::Command::Render(args) => iterations(&args),
                _ => unreachable!(),
            }
        };
        assert_eq!(iterations(&[]), DEFAULT_ITERATIONS);
        assert_eq!(iterations(&["--time-limit", "120"]), u64::MAX);
        assert_eq!(iterations(&["--target-error", "0.05"]), u64::MAX);
        assert_eq!(iterations(&["--time-limit", "120", "--iterations", "9"]), 9);
        assert_eq!(iterations(&["--iterations", "3"]), 3);
    }

    /// The radius reduction's steps: the nearest whole number of
    /// `--radius-photons` in an iteration, within 1..=MAX_RADIUS_STEPS.
    #[test]
    fn an_iteration_counts_its_photons_in_steps() {
        assert_eq!(radius_steps(65536, 65536), 1);
        assert_eq!(radius_steps(64 * 65536, 65536), 64);
        assert_eq!(radius_steps(1000, 65536), 1);
        assert_eq!(radius_steps(3 * 65536 / 2, 65536), 2);
        assert_eq!(radius_steps(1 << 40, 1), crate::sppm::MAX_RADIUS_STEPS);
        assert_eq!(radius_steps(5, 0), 5);
        // And the eye points that follow them by default.
        let points = crate::cli::default_eye_points;
        let got: Vec<u32> = [1, 4, 16, 64, 1024].map(points).to_vec();
        assert_eq!(got, [1, 1, 2, 4, 16]);
        // And the eye rays: one up to S = 2, then S (at most 256), never
        // fewer than the points.
        let rays = |s: u32| crate::cli::default_eye_rays(s, points(s));
        let got: Vec<u32> = [1, 2, 3, 4, 64, 1024].map(rays).to_vec();
        assert_eq!(got, [1, 1, 3, 4, 64, 256]);
        assert_eq!(crate::cli::default_eye_rays(2, 2), 2);
    }

    #[test]
    fn default_resolution_follows_the_aspect_ratio() {
        assert_eq!(resolution(None, None, 1.0), (512, 512));
        assert_eq!(resolution(None, None, 2.0), (512, 256));
        assert_eq!(resolution(Some(300), None, 1.5), (300, 200));
        assert_eq!(resolution(None, Some(100), 1.5), (150, 100));
        assert_eq!(resolution(Some(7), Some(9), 1.5), (7, 9));
        assert_eq!(resolution(None, None, f32::NAN), (512, 512));
    }
}
