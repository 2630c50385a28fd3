//! The command line, with every default visible in `--help`: the commands
//! here, the flags that become an SPPM/PPM iteration's settings in
//! `iteration`, the benchmarks' in `bench`, and the value parsers, which
//! name the flag and what is wrong with its value, in `values`.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

pub mod applies;
mod bench;
mod iteration;
mod values;

pub use bench::{
    AccuracyArgs, Exclude, ModelArgs, PhotonRule, RunningWorkers, ScalingArgs, TimeToErrorArgs,
};
pub use iteration::{
    CameraArgs, FromScene, ProgressiveArgs, RADIUS_FOOTPRINTS, default_eye_points,
    default_eye_rays, iteration_settings, photon_chains,
};
use values::*;

#[derive(Parser, Debug)]
#[command(
    name = "sppm",
    version,
    about = "A distributed stochastic progressive photon mapping renderer"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Render a glTF scene to a linear-RGB EXR (and a PNG preview beside it).
    Render(Box<RenderArgs>),
    /// Compare an EXR with a reference EXR: RMSE, relative RMSE, channel means, 8x8-block RMSE.
    Compare {
        image: PathBuf,
        reference: PathBuf,
        #[command(flatten)]
        exclude: Exclude,
        /// Also list the N kept pixels that hold the most squared error, and the share they hold.
        #[arg(long, value_name = "N", default_value_t = 0)]
        worst: usize,
    },
    /// Average EXRs of the same size (e.g. passes with different seeds) into one; with two or more, OUT-stem.variance.exr is the variance of the mean.
    Average {
        /// The images, at least one.
        #[arg(required = true)]
        images: Vec<PathBuf>,
        /// The mean's EXR (a path ending in .exr; its PNG preview goes beside it).
        #[arg(long, value_parser = exr_path)]
        out: PathBuf,
    },
    /// Benchmarks: error against time for each integrator, and scaling with workers.
    #[command(subcommand)]
    Bench(Bench),
}

#[derive(Subcommand, Debug)]
pub enum Bench {
    /// Each integrator for a time budget: RMSE against a reference at log-spaced times (accuracy.csv, accuracy.png).
    Accuracy(Box<AccuracyArgs>),
    /// Draw accuracy.png again from accuracy CSVs (ours or another renderer's), without rendering.
    Plot {
        #[arg(required = true)]
        csv: Vec<PathBuf>,
        /// The PNG to write.
        #[arg(long)]
        out: PathBuf,
        /// Fit the slopes over rows after this many seconds [default: the last row's time / 30].
        #[arg(long, value_parser = positive_seconds)]
        fit_from: Option<f64>,
        #[arg(long, default_value = "error against time")]
        title: String,
    },
    /// SPPM with 1, 2, 4 ... workers: photons/s, efficiency, bytes on the wire, merge, camera pass, idle (scaling.csv).
    Scaling(Box<ScalingArgs>),
    /// Weak scaling of a cluster larger than this machine, from `bench scaling` runs only (model.csv).
    Model(Box<ModelArgs>),
    /// SPPM with 1, 2 ... workers against a reference: the time each takes to a given error, and the speed-up (time_to_error.csv, speedup.png).
    TimeToError(Box<TimeToErrorArgs>),
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum Integrator {
    /// Stochastic progressive photon mapping (Hachisuka & Jensen 2009).
    Sppm,
    /// Progressive photon mapping (Hachisuka, Ogaki & Jensen 2008): the visible points of iteration 0 throughout.
    Ppm,
    /// The reference path tracer (tiles).
    Pt,
    /// Classic photon mapping (Jensen 1996): global and caustic maps, final gathering, irradiance cache (tiles).
    Pm,
}

/// SPPM/PPM kernels.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum KernelArg {
    /// 1 - 10 t^3 + 15 t^4 - 6 t^5, normalised over the disk (Hachisuka, Jarosz & Jensen 2010).
    Smooth,
    /// Constant over the disk (Hachisuka & Jensen 2009): no bias estimate.
    Disk,
}

/// Where SPPM/PPM photons draw their random numbers.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum SamplerArg {
    /// Each photon its own independent stream.
    Independent,
    /// The first 30 numbers of a photon from an Owen-scrambled Sobol sequence, each 2^16 photons of an iteration one scramble.
    Sobol,
}

/// Where SPPM/PPM photons come from.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum PhotonSamplerArg {
    /// Independent photons in iteration 0; from iteration 1 the adaptive chains if fewer than 1 in 27 of iteration 0's first 65,536 reached a visible point, else independent photons (the decision is logged and kept in the checkpoint).
    Auto,
    /// Each photon its own independent stream.
    Independent,
    /// The first 30 numbers of a photon from an Owen-scrambled Sobol sequence, each 2^16 photons of an iteration one scramble.
    Sobol,
    /// Markov chains of --chain-photons photons that seek the paths the camera sees (Hachisuka & Jensen 2011): independent uniform photons, exchanged into a chain whose mutations keep only paths that deposit into a visible point.
    Adaptive,
}

/// Which part of photon mapping's radiance to render (for checks).
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum PmTerm {
    /// Everything.
    All,
    /// Emission and next-event estimation only.
    Direct,
    /// The caustic map's estimate only.
    Caustic,
    /// Final gathering (or the global map with --pm-direct) only.
    Indirect,
}

/// The guides a denoiser takes (`--aovs`), each written beside the image.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum AovArg {
    /// STEM.albedo.exr: the reflectance at the first surface past mirrors and glass, times their tint (RGB).
    Albedo,
    /// STEM.normal.exr: that surface's shading normal, XYZ in the scene file's world frame (glTF's: +Y up).
    Normal,
    /// STEM.depth.exr: metres along the camera's view axis to the first surface hit (channel Y; 1e10 where none).
    Depth,
}

/// How an SPPM/PPM iteration's camera pass is shared among the workers
/// (`sppm::share`); the image is the same bytes with each.
#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum CameraPass {
    /// Whole with one worker; else iterations 1-4 try whole and divided in turn, and the faster is kept (said on
    /// stderr).
    Auto,
    /// Every worker traces every pixel's visible point.
    Whole,
    /// Each worker traces its own rows' visible points, and the coordinator passes them to the others.
    Divided,
}

#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// The scene: a .gltf (with its buffers and images) or a .glb file.
    pub scene: PathBuf,
    /// Output EXR (a path ending in .exr); the PNG preview goes beside it with the same stem.
    #[arg(long, value_parser = exr_path)]
    pub out: PathBuf,
    #[arg(long, value_enum, default_value_t = Integrator::Sppm)]
    pub integrator: Integrator,
    /// Photons per job handed to a worker: only the grain of the scheduling (photon sums are exact integers, so the image
    /// does not depend on it) [default: pm 16384; SPPM/PPM the iteration's photons over 4 jobs per live worker up to 16 workers, 2 per worker from 32, at least 16384 and at most 4194304].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=(1 << 24)))]
    pub photon_batch: Option<u32>,
    /// SPPM/PPM: partials are added up on the way (an aggregation tree), each relay adding at most this many of
    /// other workers' (0: no tree; not over TLS).
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u32).range(0..=4096))]
    pub fan_in: u32,
    /// SPPM/PPM: the partials the coordinator itself takes an iteration: with more workers the tree starts, with this
    /// many roots (few keep the coordinator's work the same for any number of workers; a root lost loses more photons).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub coordinator_fan_in: u32,
    /// SPPM/PPM: with a tree, each partial comes up in this many stripes of the image's regions, each stripe up a tree
    /// of its own with other relays, so that no relay's link carries more than about one partial; taken flat, this
    /// many stripes a round shared out among the workers, encoded and decoded on several cores at once (1: whole).
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub take_stripes: u32,
    /// Also write the guides a denoiser takes, each beside --out as STEM.NAME.exr: first hits of 16 camera samples a
    /// pixel, traced before the render (so they are there from the first snapshot), the same bytes for any workers.
    #[arg(long, value_enum, value_delimiter = ',', value_name = "AOV,...")]
    pub aovs: Vec<AovArg>,
    /// SPPM/PPM: who traces the visible points (the image is the same bytes either way).
    #[arg(long, value_enum, default_value_t = CameraPass::Auto)]
    pub camera_pass: CameraPass,
    #[command(flatten)]
    pub camera: CameraArgs,
    #[command(flatten)]
    pub progressive: ProgressiveArgs,
    #[command(flatten)]
    pub tiled: TiledArgs,
    #[command(flatten)]
    pub pm: PmArgs,
    #[command(flatten)]
    pub cluster: ClusterArgs,
    /// No progress bar (nor progress lines).
    #[arg(long)]
    pub quiet: bool,
    /// When standard error is not a terminal (a log), a progress line every S seconds instead of the bar.
    #[arg(long, value_name = "S", default_value_t = 10.0, value_parser = positive_seconds)]
    pub progress_every: f64,
    /// SPPM/PPM: serve Prometheus metrics (OpenMetrics text) at http://ADDR/metrics while the render runs: iterations,
    /// photons traced and merged, photons/s, per-worker jobs, failures, late calls and backups, merge time, bytes in
    /// and out, the error estimate's median and coverage, checkpoint age. They name no secret and carry no image.
    #[arg(long, value_name = "ADDR")]
    pub metrics: Option<std::net::SocketAddr>,
    /// SPPM/PPM: serve a live status page at http://ADDR/ (the image as snapshots are written, the error map, the
    /// workers, the error curve, iterations, photons/s and ETA; the same as JSON at /status.json). Off loopback it
    /// needs --token, and every request must present it (?token=T).
    #[arg(long, value_name = "ADDR")]
    pub status: Option<std::net::SocketAddr>,
    /// The flags the command line gave (clap ids), not defaulted: checked
    /// against the integrator (`applies`).
    #[arg(skip)]
    pub given: Vec<String>,
}

/// The tiled integrators (pt, pm): samples and tiles.
#[derive(Args, Debug, Clone)]
#[command(next_help_heading = "Tiled integrators (pt, pm)")]
pub struct TiledArgs {
    /// Samples per pixel (pt, pm) [default: 64 for pt, 4 for pm].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1_048_576))]
    pub spp: Option<u32>,
    /// Side of the square tiles handed to workers, in pixels.
    #[arg(long, default_value_t = 32, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub tile_size: u32,
}

/// Classic photon mapping: the maps, the estimate, gathering and the cache.
#[derive(Args, Debug, Clone)]
#[command(next_help_heading = "Photon mapping (pm)")]
pub struct PmArgs {
    /// pm: photons in the global map (at least; whole batches are kept).
    #[arg(long, default_value_t = 200_000, value_parser = clap::value_parser!(u64).range(1..=(1u64 << 32)))]
    pub global_photons: u64,
    /// pm: photons in the caustic map (at least; whole batches are kept).
    #[arg(long, default_value_t = 50_000, value_parser = clap::value_parser!(u64).range(1..=(1u64 << 32)))]
    pub caustic_photons: u64,
    /// pm: photons per radiance estimate (the k nearest).
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u32).range(1..=10_000))]
    pub pm_k: u32,
    /// pm: largest radius of a radiance estimate in metres [default: the scene's diagonal / 20].
    #[arg(long, value_parser = positive_metres)]
    pub pm_max_radius: Option<f64>,
    /// pm: final-gather rays per visible point.
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=65_536))]
    pub final_gather: u32,
    /// pm: query the global map at the first diffuse vertex instead of final gathering (noisy by design).
    #[arg(long, conflicts_with = "irradiance_cache")]
    pub pm_direct: bool,
    /// pm: irradiance caching for final gathering, with Ward's error bound a (smaller: more records, closer to plain gathering).
    #[arg(long, num_args = 0..=1, default_missing_value = "0.2", value_parser = cache_quality)]
    pub irradiance_cache: Option<f64>,
    /// pm: render one part of the radiance only.
    #[arg(long, value_enum, default_value_t = PmTerm::All)]
    pub pm_term: PmTerm,
}

/// Where the workers come from, how they are reached, and their deadline.
#[derive(Args, Debug, Clone)]
#[command(next_help_heading = "Workers")]
pub struct ClusterArgs {
    /// CA certificate (PEM) that signed the workers' TLS certificates: talk TLS to --connect and joining workers.
    #[arg(long)]
    pub tls_ca: Option<PathBuf>,
    /// Name to check the workers' certificates against [default: the host of each address].
    #[arg(long, requires = "tls_ca")]
    pub tls_domain: Option<String>,
    /// TLS certificate and key (PEM) of the --listen service, for joining workers.
    #[arg(long, requires = "tls_key")]
    pub tls_cert: Option<PathBuf>,
    #[arg(long, requires = "tls_cert")]
    pub tls_key: Option<PathBuf>,
    /// Listen here for workers that join the render (`sppm-worker --join`); needs --token.
    #[arg(long)]
    pub listen: Option<std::net::SocketAddr>,
    /// Local worker processes to spawn, sharing the cores [default: one, with every core].
    /// (0 with --listen: only workers that join.)
    #[arg(long, conflicts_with = "connect", value_parser = clap::value_parser!(u32).range(0..=1024))]
    pub workers: Option<u32>,
    /// Use running workers instead of spawning local ones: host:port,... (one comma-separated value; the flag may
    /// be given again).
    #[arg(long, value_delimiter = ',')]
    pub connect: Vec<String>,
    /// The render's shared secret: workers serve only a coordinator that presents it
    /// [default for spawned workers: a random one].
    #[arg(long, env = "SPPM_TOKEN", hide_env_values = true, value_parser = sppm_proto::token::TokenParser)]
    pub token: Option<String>,
    /// Seconds a worker may take for one call (tile, batch, camera pass) before
    /// its work goes to another worker [default: 10 x the slowest call of the same kind so far, at least 5 s].
    #[arg(long, value_parser = positive_seconds)]
    pub deadline: Option<f64>,
}
