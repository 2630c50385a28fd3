//! The flags of `sppm bench`.

use super::Integrator;
use super::values::*;
use clap::Args;
use std::path::PathBuf;

/// Which pixels a comparison with a reference leaves out: one setting for
/// `sppm compare`, `bench accuracy` and `bench time-to-error`.
#[derive(Args, Debug, Clone, Copy, Default)]
pub struct Exclude {
    /// Leave out pixels within one pixel of a reference value above V (emitters seen directly, whose
    /// anti-aliased edges measure camera sampling, not light transport) [default: keep every pixel].
    #[arg(long, value_name = "V", value_parser = positive_fraction)]
    pub exclude_above: Option<f64>,
}

#[derive(Args, Debug, Clone)]
pub struct AccuracyArgs {
    pub scene: PathBuf,
    /// The reference EXR; its size is the benchmark's. A `<stem>.variance.exr` beside it (from `sppm average`) is its noise.
    #[arg(long)]
    pub reference: PathBuf,
    /// Seconds per integrator, counted from when the workers have the scene.
    #[arg(long, default_value_t = 60.0, value_parser = positive_seconds)]
    pub time_limit: f64,
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "sppm,ppm,pm,pt"
    )]
    pub integrators: Vec<Integrator>,
    /// Folder for accuracy.csv and accuracy.png [default: only print the table].
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Another renderer's timings (a CSV with columns integrator, seconds, relative_rmse): more lines on the plot.
    #[arg(long)]
    pub compare: Vec<PathBuf>,
    /// Render flags for one integrator, INTEGRATOR=FLAGS (e.g. 'pm=--irradiance-cache 0.1 --pm-k 50') [default: pm=--irradiance-cache 0.2].
    #[arg(long = "flags", value_name = "INTEGRATOR=FLAGS")]
    pub flags: Vec<String>,
    #[command(flatten)]
    pub exclude: Exclude,
    /// Fit the slope over checkpoints after this many seconds [default: the budget / 30].
    #[arg(long, value_parser = positive_seconds)]
    pub fit_from: Option<f64>,
    /// Local worker processes, sharing the cores [default: one with every core, as `sppm render`].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub workers: Option<u32>,
    /// Seed of the benchmark's renders (pt and pm passes derive one each; none repeats a reference pass's 1..8).
    #[arg(long, default_value_t = 1000)]
    pub seed: u64,
}

/// Workers already running, for the benchmarks that can use them.
#[derive(Args, Debug, Clone)]
pub struct RunningWorkers {
    /// Use running workers instead of spawning local ones (host:port,...): each count takes the first N.
    #[arg(long, value_delimiter = ',')]
    pub connect: Vec<String>,
    /// The --connect workers' shared secret.
    #[arg(long, env = "SPPM_TOKEN", hide_env_values = true, requires = "connect", value_parser = sppm_proto::token::TokenParser)]
    pub token: Option<String>,
}

#[derive(Args, Debug, Clone)]
pub struct ScalingArgs {
    pub scene: PathBuf,
    /// Worker counts to measure, each with --threads threads.
    #[arg(long, value_delimiter = ',', default_value = "1,2,4", value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub workers: Vec<u32>,
    /// Rendering threads per worker (1: one worker is one core, so the counts compare cores).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: u32,
    #[arg(long, default_value_t = 256, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub width: u32,
    #[arg(long, default_value_t = 256, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub height: u32,
    /// Iterations measured per worker count (after one warm-up iteration).
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u64).range(1..))]
    pub iterations: u64,
    /// Photons per iteration [default: the pixel count].
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=(1u64 << 40)))]
    pub photons_per_iteration: Option<u64>,
    /// As `sppm render --photon-batch`.
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=(1 << 24)))]
    pub photon_batch: Option<u32>,
    /// As `sppm render --fan-in`.
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u32).range(0..=4096))]
    pub fan_in: u32,
    /// As `sppm render --coordinator-fan-in`.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub coordinator_fan_in: u32,
    /// As `sppm render --take-stripes`.
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub take_stripes: u32,
    /// As `sppm render --camera-pass`: auto, whole or divided.
    #[arg(long, value_enum, default_value_t = super::CameraPass::Auto, hide_possible_values = true)]
    pub camera_pass: super::CameraPass,
    /// As `sppm render --eye-rays`: camera paths a pixel an iteration (what a big iteration's camera pass costs).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub eye_rays: u32,
    /// As `sppm render --eye-points` (at most --eye-rays).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub eye_points: u32,
    /// Weak scaling: --photons-per-iteration (or the pixel count) per worker, so an iteration's photons grow with the workers.
    #[arg(long)]
    pub weak: bool,
    /// More `sppm render` flags for the iteration measured, which is otherwise the default render's (e.g. '--specular-paths 1').
    #[arg(long, value_name = "FLAGS", allow_hyphen_values = true)]
    pub flags: Option<String>,
    /// A load test of the coordinator: replay workers (a load generator, one process on loopback; they trace the
    /// first iteration once and then answer at once with what it gave), weak scaling. The image means nothing.
    #[arg(long, conflicts_with_all = ["threads", "connect"])]
    pub replay: bool,
    #[command(flatten)]
    pub running: RunningWorkers,
    /// Folder for scaling.csv [default: only print the table].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// `sppm bench model`: weak scaling past this machine, from measured runs only.
#[derive(Args, Debug)]
pub struct ModelArgs {
    /// scaling.csv of `sppm bench scaling --workers 1 --threads T` (real workers): tracing, the camera pass,
    /// one partial's take, its bytes, the radii's bytes, the merge.
    #[arg(long)]
    pub run: PathBuf,
    /// scaling.csv of `sppm bench scaling --replay` (the load test): the coordinator's CPU per photon job.
    #[arg(long)]
    pub replay: PathBuf,
    /// Milliseconds of a relay of 16 children (`cargo bench -p sppm-worker --bench partial`: decode and add).
    #[arg(long, value_parser = positive_fraction)]
    pub relay_ms: f64,
    /// Milliseconds to encode a relay's sum (the same bench: encode and protobuf).
    #[arg(long, value_parser = positive_fraction)]
    pub encode_ms: f64,
    /// Cores the partial bench ran on [default: this machine's].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub bench_cores: Option<u32>,
    /// Every link's rate, in Gbit/s, as shaped in the namespace run (benches/netns.sh).
    #[arg(long, default_value_t = 10.0, value_parser = positive_fraction)]
    pub link_gbits: f64,
    /// One-way latency of a link, in ms: assumed (netem, which would measure it, is not in this kernel).
    #[arg(long, default_value_t = 0.1, value_parser = non_negative_fraction)]
    pub latency_ms: f64,
    /// Cores of each modelled worker machine.
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub cores: u32,
    /// Photons each core traces per iteration.
    #[arg(long, default_value_t = 65536, value_parser = clap::value_parser!(u64).range(1..=(1u64 << 32)))]
    pub photons_per_core: u64,
    /// As `sppm render --fan-in`.
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u32).range(2..=4096))]
    pub fan_in: u32,
    /// As `sppm render --coordinator-fan-in`.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub coordinator_fan_in: u32,
    /// As `sppm render --take-stripes`.
    #[arg(long, default_value_t = 16, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub take_stripes: u32,
    /// Worker counts to model.
    #[arg(long, value_delimiter = ',', default_value = "1,4,16,64,256", value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub workers: Vec<u32>,
    /// The time to a given error too: SIZE:RATIO pairs, the error at equal photons of iterations SIZE times the default photons over the default iterations' (benches/photons-per-iteration.sh, 1:1 first).
    #[arg(long, requires_all = ["error_exponent", "eye_ray_ms", "eye_point_ms", "deposit_ns"])]
    pub error_ratios: Option<String>,
    /// The error's fall with photons at the default iterations: E ~ photons^-GAMMA.
    #[arg(long, value_name = "GAMMA", value_parser = positive_fraction)]
    pub error_exponent: Option<f64>,
    /// Core-milliseconds of one more eye ray a pixel over the image (`sppm bench scaling --eye-rays K` against 1).
    #[arg(long, value_parser = non_negative_fraction)]
    pub eye_ray_ms: Option<f64>,
    /// Core-milliseconds of one more visible point a pixel over the image (`--eye-points J` against 1).
    #[arg(long, value_parser = non_negative_fraction)]
    pub eye_point_ms: Option<f64>,
    /// Core-nanoseconds a photon spends on each visible point of a region past the first (the same runs' tracing).
    #[arg(long, value_parser = non_negative_fraction)]
    pub deposit_ns: Option<f64>,
    /// Folder for model.csv [default: only print the table].
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// How `sppm bench time-to-error` sets each count's photons per iteration.
#[derive(Copy, Clone, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum PhotonRule {
    /// The render's photons per iteration (its default, or --flags') for every count: the same image, sooner.
    Fixed,
    /// That many per worker: iterations grow with the workers (weak scaling).
    PerWorker,
}

#[derive(Args, Debug, Clone)]
pub struct TimeToErrorArgs {
    pub scene: PathBuf,
    /// The reference EXR; the render is its size times --scale. A `<stem>.variance.exr` beside it is its noise.
    #[arg(long)]
    pub reference: PathBuf,
    /// Render at this multiple of the reference's size, each k x k block averaged before scoring.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=16))]
    pub scale: u32,
    /// Worker counts, each with --threads threads (or the first N --connect workers).
    #[arg(long, value_delimiter = ',', default_value = "1,2", value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub workers: Vec<u32>,
    /// Rendering threads per local worker.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub threads: u32,
    /// Seconds per render (wall, less the benchmark's scoring).
    #[arg(long, default_value_t = 120.0, value_parser = positive_seconds)]
    pub time_limit: f64,
    /// The target: relative RMSE of 8 x 8 block means [default: what the first count reaches at half the budget in round 0].
    #[arg(long, value_parser = positive_fraction)]
    pub error: Option<f64>,
    #[command(flatten)]
    pub exclude: Exclude,
    /// Photons per iteration for each count.
    #[arg(long, value_enum, default_value = "fixed")]
    pub photons: PhotonRule,
    /// Rounds; each renders every count in turn (A, B, A, B ...) with seed --seed + round.
    #[arg(long, default_value_t = 2, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub rounds: u32,
    /// Seed of round 0 (none repeats a reference pass's 1..8).
    #[arg(long, default_value_t = 1000)]
    pub seed: u64,
    /// More `sppm render` flags for SPPM (e.g. '--photons-per-iteration 1048576').
    #[arg(long, allow_hyphen_values = true)]
    pub flags: Option<String>,
    #[command(flatten)]
    pub running: RunningWorkers,
    /// Folder for time_to_error.csv, time_to_error_curves.csv, time_to_error.png and speedup.png [default: only print].
    #[arg(long)]
    pub out: Option<PathBuf>,
}
