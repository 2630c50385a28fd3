//! The command line, with every default visible in `--help`.

use clap::{Args, Parser, Subcommand, ValueEnum};
use std::path::PathBuf;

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
        /// Leave out pixels within one pixel of a reference value above V.
        #[arg(long, value_name = "V", value_parser = positive_fraction)]
        exclude_above: Option<f64>,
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
    /// Leave out pixels within one pixel of a reference value above V (emitters seen directly, whose
    /// anti-aliased edges measure camera sampling, not light transport) [default: keep every pixel].
    #[arg(long, value_name = "V", value_parser = positive_fraction)]
    pub exclude_above: Option<f64>,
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
    /// Weak scaling: --photons-per-iteration (or the pixel count) per worker, so an iteration's photons grow with the workers.
    #[arg(long)]
    pub weak: bool,
    /// A load test of the coordinator: replay workers (a load generator, one process on loopback; they trace the
    /// first iteration once and then answer at once with what it gave), weak scaling. The image means nothing.
    #[arg(long, conflicts_with_all = ["threads", "connect"])]
    pub replay: bool,
    /// Use running workers instead of spawning local ones (host:port,...): each count takes the first N.
    #[arg(long, value_delimiter = ',')]
    pub connect: Vec<String>,
    /// The --connect workers' shared secret.
    #[arg(long, env = "SPPM_TOKEN", hide_env_values = true, requires = "connect", value_parser = sppm_proto::token::parse_token)]
    pub token: Option<String>,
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
    /// Folder for model.csv [default: only print the table].
    #[arg(long)]
    pub out: Option<PathBuf>,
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
    /// does not depend on it) [default: pm 16384; SPPM/PPM the iteration's photons over 4 jobs per live worker up to 16 workers, 2 per worker from 32, at least 16384].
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
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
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
}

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
    /// SPPM/PPM photons' random numbers: independent streams, or scrambled Sobol (stratified within each 2^16 photons of an iteration).
    #[arg(long, value_enum, default_value_t = SamplerArg::Independent)]
    pub photon_sampler: SamplerArg,
    /// SPPM/PPM camera samples (position in the pixel, lens point) and first light sample: from each pixel's own scrambled Sobol sequence over its iterations (stratified; the error bound then overstates the noise), or independent every iteration.
    #[arg(long, value_enum, default_value_t = SamplerArg::Sobol)]
    pub camera_sampler: SamplerArg,
    /// SPPM/PPM: in a pixel whose centre sees a mirror or glass, the emission seen along mirrors and glass (a small light through a glass sphere) is averaged over this many camera rays an iteration, the visible point's path and N - 1 more that follow the mirrors and glass alone (1: the path alone; PPM: a pixel's strata share them, each stratum ceil(N / strata)).
    #[arg(long, default_value_t = 8, value_parser = clap::value_parser!(u32).range(1..=256))]
    pub specular_paths: u32,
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
    /// Initial photon radius of every region, in metres [default: --radius-footprints].
    #[arg(long, value_parser = positive_metres)]
    pub initial_radius: Option<f64>,
    /// Initial photon radius of each region in footprints of its pixel (or PPM stratum) at its first visible point, traced through mirrors and glass; at most, and where the footprint is unknown, 4 x the scene's diagonal / the regions' larger side.
    #[arg(long, default_value_t = crate::settings::RADIUS_FOOTPRINTS, value_parser = positive_footprints)]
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
    #[arg(long, env = "SPPM_TOKEN", hide_env_values = true, value_parser = sppm_proto::token::parse_token)]
    pub token: Option<String>,
    /// Seconds a worker may take for one call (tile, batch, camera pass) before
    /// its work goes to another worker [default: 10 x the slowest call of the same kind so far, at least 5 s].
    #[arg(long, value_parser = positive_seconds)]
    pub deadline: Option<f64>,
}

/// The longest time a flag takes, in seconds (some 31.7 years): a
/// `Duration` holds it, where `1e300` panicked on the conversion.
pub const MAX_SECONDS: f64 = 1e9;

fn positive_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= MAX_SECONDS => Ok(v),
        _ => Err(format!("{s:?} is not a number of seconds in (0, 1e9]")),
    }
}

/// Lengths the flags take, in metres: the workers trace in f32 and
/// square radii, so a length and its square must be normal f32 numbers
/// (1e39 was inf there, 1e-50 zero).
const LENGTHS: std::ops::RangeInclusive<f64> = 1e-15..=1e15;

fn positive_metres(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if LENGTHS.contains(&v) => Ok(v),
        _ => Err(format!("{s:?} is not a length in [1e-15, 1e15] metres")),
    }
}

/// A path that ends in `.exr`: the PNG preview and the error maps go
/// beside it with its stem, so `x.png` would have been overwritten by
/// its own preview.
fn exr_path(s: &str) -> Result<PathBuf, String> {
    let p = PathBuf::from(s);
    match p.extension().and_then(|e| e.to_str()) {
        Some(e) if e.eq_ignore_ascii_case("exr") => Ok(p),
        _ => Err(format!(
            "{s:?} is not an EXR path: the output ends in .exr, and its PNG preview is written beside it"
        )),
    }
}

/// A radius in footprints, in (0, 10^4]: past that the largest radius
/// holds every region anyway.
fn positive_footprints(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 1e4 => Ok(v),
        _ => Err(format!("{s:?} is not a number of footprints in (0, 10000]")),
    }
}

/// A square number of eye rays a pixel, 1 to 64: the pixel's strata are
/// a k x k grid.
fn square_samples(s: &str) -> Result<u32, String> {
    let k: u32 = s
        .parse()
        .map_err(|_| format!("{s:?} is not a whole number of samples"))?;
    let i = k.isqrt();
    match k {
        0 => Err("0 samples: give at least 1".into()),
        65.. => Err(format!("{k} is more than 64 samples a pixel")),
        _ if i * i == k => Ok(k),
        _ => Err(format!(
            "{k} is not a square: the strata are a k x k grid of the pixel (try {} or {})",
            i * i,
            (i + 1) * (i + 1)
        )),
    }
}

fn finite_seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(format!("{s:?} is not a finite time in seconds")),
    }
}

fn non_negative_metres(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v == 0.0 || LENGTHS.contains(&v) => Ok(v),
        _ => Err(format!(
            "{s:?} is not 0 or a length in [1e-15, 1e15] metres"
        )),
    }
}

fn cache_quality(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 10.0 => Ok(v),
        _ => Err(format!("{s:?} is not an error bound a in (0, 10]")),
    }
}

fn non_negative_fraction(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!("{s:?} is not a finite number >= 0")),
    }
}

fn positive_fraction(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        _ => Err(format!("{s:?} is not a positive number")),
    }
}

fn unit_half_open(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v <= 1.0 => Ok(v),
        _ => Err(format!("{s:?} is not a number in (0, 1]")),
    }
}

fn unit_open(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v > 0.0 && v < 1.0 => Ok(v),
        _ => Err(format!("{s:?} is not a number strictly between 0 and 1")),
    }
}
