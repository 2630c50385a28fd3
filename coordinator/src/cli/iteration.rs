//! The flags of the image, the camera and SPPM/PPM, and the one place
//! where they become the iteration's settings that the workers receive
//! (`sppm_proto::iteration::IterationSettings`, docs/design.md, "The
//! iteration's contract"): a new setting of the photon loop is a flag
//! here, a field there, and the code that reads it.
//!
//! Step 0 of an SPPM/PPM iteration: the flags (docs/design.md, "The iteration, step by step").

use super::values::*;
use super::{KernelArg, PhotonSamplerArg, SamplerArg};
use clap::Args;
use sppm_proto::iteration::{
    FluxUnit, FootprintRadius, IterationSettings, Kernel, Lens, PhotonChains, Sequence,
};
use std::path::PathBuf;

/// A region's initial radius in footprints (the radius of the disk as
/// large as its pixel's footprint at the visible point): the default of
/// `--radius-footprints`, chosen by measurement (benches/HISTORY.md, "The
/// initial radius from the pixel's footprint").
pub const RADIUS_FOOTPRINTS: f64 = 4.0;

/// The image, the seed and the camera, for every integrator.
#[derive(Args, Debug, Clone)]
#[command(next_help_heading = "Image and camera (every integrator)")]
pub struct CameraArgs {
    /// Image width in pixels [default: 512, or from --height and the camera's aspect ratio].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub width: Option<u32>,
    /// Image height in pixels [default: from the width and the camera's aspect ratio].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub height: Option<u32>,
    /// Seed of every random number of the render.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Largest number of scattering events per path (camera paths; and photon paths, unless
    /// --max-photon-depth); 0 = unbounded (Russian roulette).
    #[arg(long, default_value_t = 0)]
    pub max_depth: u32,
    /// Thin-lens aperture radius in metres (overrides the camera's `aperture_radius` extra; 0 = pinhole).
    #[arg(long, value_parser = non_negative_metres)]
    pub aperture: Option<f64>,
    /// Distance in focus along the view axis, metres (overrides the camera's `focus_distance` extra).
    #[arg(long, value_parser = positive_metres)]
    pub focus_distance: Option<f64>,
    /// Shutter interval OPEN,CLOSE in animation seconds, for motion blur (sppm, ppm) [default: the scene at time 0].
    #[arg(long, value_delimiter = ',', value_parser = finite_seconds)]
    pub shutter: Vec<f64>,
}

/// SPPM and PPM: iterations, the radius, the error target, snapshots and checkpoints.
#[derive(Args, Debug, Clone)]
#[command(next_help_heading = "SPPM and PPM")]
pub struct ProgressiveArgs {
    /// SPPM/PPM iterations (each: a camera pass and a photon pass) [default: 64; with --time-limit or
    /// --target-error, as many as those take].
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub iterations: Option<u64>,
    /// Photons per iteration [default: the region count: the pixel count, times --ppm-samples for ppm].
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=(1u64 << 40)))]
    pub photons_per_iteration: Option<u64>,
    /// Stop after the iteration that crosses this many seconds.
    #[arg(long, value_parser = positive_seconds)]
    pub time_limit: Option<f64>,
    /// SPPM/PPM density-estimation kernel: smooth (its Laplacian gives the bias estimate) or disk.
    #[arg(long, value_enum, default_value_t = KernelArg::Smooth)]
    pub kernel: KernelArg,
    /// SPPM/PPM photons: chosen by iteration 0 (auto), independent streams, scrambled Sobol (stratified within each 2^16 photons of an iteration), or adaptive Markov chains towards the paths the camera sees (for light that mostly lands out of sight).
    #[arg(long, value_enum, default_value_t = PhotonSamplerArg::Auto)]
    pub photon_sampler: PhotonSamplerArg,
    /// With --photon-sampler adaptive: photons a Markov chain, each chain traced whole by one thread and restarted every iteration (a longer chain adapts its mutations over more steps; photon jobs are rounded up to whole chains).
    #[arg(long, default_value_t = DEFAULT_CHAIN_PHOTONS, value_parser = clap::value_parser!(u32).range(1..=sppm_proto::iteration::MAX_CHAIN_LENGTH as i64))]
    pub chain_photons: u32,
    /// SPPM/PPM camera samples (position in the pixel, lens point) and first light sample: from each pixel's own scrambled Sobol sequence over its iterations (stratified; the error bound then overstates the noise), or independent every iteration.
    #[arg(long, value_enum, default_value_t = SamplerArg::Sobol)]
    pub camera_sampler: SamplerArg,
    /// SPPM/PPM: in a pixel whose centre sees a mirror or glass, or that sees a light straight, the emission seen straight and along mirrors and glass (a small light through a glass sphere, a light's edge) is averaged over this many camera rays an iteration, the visible point's path and N - 1 more that follow the mirrors and glass alone (1: the path alone; PPM: a pixel's strata share them, each stratum ceil(N / strata)).
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub specular_paths: u32,
    /// SPPM/PPM: in a pixel at a light's edge, seen straight or along mirrors and glass (the emission that a 3 x 3 grid of rays over the pixel, through its corners, edge midpoints and centre, finds along mirrors and glass, four chains a ray fixed for the render, is not the same for all 36), the same average over this many rays (the larger of this and --specular-paths; PPM: ceil(N / strata) a stratum). Such pixels are few (a light's outline), and their value is the light's coverage of the pixel, which falls only with the rays.
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub edge_paths: u32,
    /// SPPM/PPM: photon paths end at their D-th surface (a photon deposits at the diffuse ones after its first, whose
    /// light is direct light's); 0 = unbounded (Russian roulette) [default: --max-depth].
    #[arg(long, value_name = "D")]
    pub max_photon_depth: Option<u32>,
    /// SPPM/PPM: stop when the estimated error bound (a pixel's largest channel bound over its largest channel) is under E for --target-coverage of the pixels.
    #[arg(long, value_parser = positive_fraction)]
    pub target_error: Option<f64>,
    /// Confidence of the error bound, in (0, 1).
    #[arg(long, default_value_t = 0.9, value_parser = unit_open)]
    pub confidence: f64,
    /// Share of pixels that must be under --target-error, in (0, 1].
    #[arg(long, default_value_t = 0.95, value_parser = unit_half_open)]
    pub target_coverage: f64,
    /// Radiance floor of the relative error, as a fraction of the image's mean (so black pixels do not block the stop).
    #[arg(long, default_value_t = 0.01, value_parser = positive_fraction)]
    pub error_floor: f64,
    /// SPPM's radius reduction alpha, in (0, 1).
    #[arg(long, default_value_t = 0.7, value_parser = unit_open)]
    pub alpha: f64,
    /// Photons that count as one step of the radius reduction: an iteration of M photons shrinks the radii as round(M / P) iterations of P photons would (at least 1, at most 1024), so bigger iterations lose nothing per photon to a larger radius [default: the default photons per iteration, the region count].
    #[arg(long, value_name = "P", value_parser = clap::value_parser!(u64).range(1..=(1u64 << 40)))]
    pub radius_photons: Option<u64>,
    /// SPPM/PPM: camera paths whose direct light each pixel (PPM: region) averages an iteration, the visible point's and K - 1 more, so a big iteration's direct light gets the samples as many default iterations would [default: the radius reduction's steps S an iteration from S = 3 up (or --eye-points, if more), at most 256; 1 up to twice the default photons].
    #[arg(long, value_name = "K", value_parser = clap::value_parser!(u32).range(1..=256))]
    pub eye_rays: Option<u32>,
    /// SPPM/PPM: of the --eye-rays, how many leave a visible point in their region, whose photon sums are their mean: the indirect light's eye rays (each point costs every photon near it a deposit) [default: ceil(sqrt(S) / 2) for S steps of the radius reduction an iteration: 1 up to 4 times the default photons, 4 at 64 times].
    #[arg(long, value_name = "J", value_parser = clap::value_parser!(u32).range(1..=256))]
    pub eye_points: Option<u32>,
    /// Initial photon radius of every region, in metres [default: --radius-footprints].
    #[arg(long, value_parser = positive_metres)]
    pub initial_radius: Option<f64>,
    /// Initial photon radius of each region in footprints of its pixel (or PPM stratum) at its first visible point, traced through mirrors and glass; at most, and where the footprint is unknown, 4 x the scene's diagonal / the regions' larger side.
    #[arg(long, default_value_t = RADIUS_FOOTPRINTS, value_parser = positive_footprints)]
    pub radius_footprints: f64,
    /// PPM: stratified eye rays a pixel, a square (1, 4, 9 ... 64), each with its own visible point and statistics for the whole render [default: the most of 16, 9, 4, 1 within 2^20 regions: 16 at 256 x 256, 4 at 512 x 512].
    #[arg(long, value_parser = square_samples)]
    pub ppm_samples: Option<u32>,
    /// Write OUT (EXR and PNG) every K iterations [default: after 1, 2, 4, ... 64, then every 64]; 0 = only at the end.
    #[arg(long)]
    pub snapshot_every: Option<u64>,
    /// Checkpoint the SPPM/PPM statistics to FILE (atomically) every K iterations and on Ctrl-C/SIGTERM.
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u64).range(1..))]
    pub checkpoint_every: u64,
    /// Continue the render saved in this checkpoint (same scene and settings; --iterations and --time-limit may change).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Resume from the --checkpoint file when it exists, start afresh when it does not: one command line that carries
    /// on after a restart (a coordinator pod that Kubernetes runs again).
    #[arg(long, requires = "checkpoint", conflicts_with = "resume")]
    pub resume_if_present: bool,
}

impl ProgressiveArgs {
    /// The checkpoint to resume from: --resume, or with --resume-if-present
    /// the --checkpoint file if it exists.
    pub fn resume_from(&self) -> Option<PathBuf> {
        match (&self.resume, &self.checkpoint) {
            (Some(r), _) => Some(r.clone()),
            (None, Some(c)) if self.resume_if_present && c.exists() => Some(c.clone()),
            _ => None,
        }
    }
}

/// `--chain-photons`' default.
pub const DEFAULT_CHAIN_PHOTONS: u32 = 4096;

/// What the iteration's settings take from the scene and the integrator
/// rather than from a flag (`settings::progressive` works them out).
pub struct FromScene {
    /// The regions' grid: the image's size times `strata` a side.
    pub width: u32,
    pub height: u32,
    /// PPM's strata along a side (SPPM: 1).
    pub strata: u32,
    /// The largest initial radius (m): every region's with
    /// `--initial-radius`, else the one where a footprint is not known.
    pub initial_radius: f64,
    /// `--shutter`, checked.
    pub shutter: Option<(f64, f64)>,
    /// The lights' total power (W), for the flux unit.
    pub light_power: f64,
    /// Steps of the radius reduction an iteration counts for
    /// (`settings::radius_steps`), the default of `--eye-rays`.
    pub radius_steps: u32,
    /// Photons an iteration (`--photons-per-iteration` or its default).
    pub photons: u64,
}

/// The default of `--eye-points` for `steps` steps of the radius reduction
/// an iteration: ceil(sqrt(steps) / 2), chosen by measurement (BENCHMARKS.md,
/// "Bigger iterations"): at equal photons, each point a pixel more lowers
/// the error less than its deposits cost, past about half the square root
/// of the iteration's size.
pub fn default_eye_points(steps: u32) -> u32 {
    ((steps.max(1) as f64).sqrt() / 2.0).ceil() as u32
}

/// The default of `--eye-rays` for `steps` steps of the radius reduction
/// an iteration and `points` visible points a pixel: S rays from S = 3 up
/// (at most 256), one below, and never fewer than the points. Chosen by
/// measurement (BENCHMARKS.md, "Bigger iterations"): at equal photons a
/// second ray at S = 2 lowered no error and cost 1.12x the time, while S
/// rays at S = 4 and 8 reached an error 1.35x and more sooner than one.
pub fn default_eye_rays(steps: u32, points: u32) -> u32 {
    let rays = if steps <= 2 { 1 } else { steps };
    rays.max(points)
        .clamp(1, sppm_proto::iteration::MAX_EYE_RAYS)
}

/// The chains of `--photon-sampler adaptive` (and of `auto` where it
/// chooses them) for iterations of `photons` photons.
pub fn photon_chains(p: &ProgressiveArgs, photons: u64) -> PhotonChains {
    PhotonChains {
        length: p.chain_photons,
        photons,
    }
}

/// The iteration's settings of these flags.
pub fn iteration_settings(c: &CameraArgs, p: &ProgressiveArgs, at: FromScene) -> IterationSettings {
    let sequence = |s: SamplerArg| match s {
        SamplerArg::Independent => Sequence::Independent,
        SamplerArg::Sobol => Sequence::Sobol,
    };
    // `settings::progressive` refuses more points than rays given.
    let eye_points = p.eye_points.unwrap_or(default_eye_points(at.radius_steps));
    let eye_rays = p
        .eye_rays
        .unwrap_or_else(|| default_eye_rays(at.radius_steps, eye_points));
    IterationSettings {
        width: at.width,
        height: at.height,
        seed: c.seed,
        max_depth: c.max_depth,
        max_photon_depth: p.max_photon_depth.unwrap_or(c.max_depth),
        lens: Lens {
            aperture_radius: c.aperture.map(|v| v as f32),
            focus_distance: c.focus_distance.map(|v| v as f32),
        },
        shutter: at.shutter,
        kernel: match p.kernel {
            KernelArg::Smooth => Kernel::Smooth,
            KernelArg::Disk => Kernel::Disk,
        },
        photon_sampler: match p.photon_sampler {
            PhotonSamplerArg::Sobol => Sequence::Sobol,
            // The adaptive chains' uniform samples are independent photons.
            PhotonSamplerArg::Auto | PhotonSamplerArg::Independent | PhotonSamplerArg::Adaptive => {
                Sequence::Independent
            }
        },
        // With `auto`, iteration 0 has none (`auto_chains`).
        photon_chains: (p.photon_sampler == PhotonSamplerArg::Adaptive)
            .then(|| photon_chains(p, at.photons)),
        camera_sampler: sequence(p.camera_sampler),
        // Rays a pixel: PPM's strata each trace their own, so they share them.
        specular_paths: p.specular_paths.div_ceil(at.strata * at.strata),
        edge_paths: p.edge_paths.div_ceil(at.strata * at.strata),
        footprint: match p.initial_radius {
            Some(_) => None,
            None => Some(FootprintRadius {
                scale: p.radius_footprints as f32,
                max: at.initial_radius as f32,
            }),
        },
        flux: FluxUnit::for_power(at.light_power),
        eye_rays,
        eye_points: eye_points.min(eye_rays),
    }
}
