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
    Render(RenderArgs),
}

#[derive(Copy, Clone, Debug, PartialEq, Eq, ValueEnum)]
pub enum Integrator {
    /// The reference path tracer (tiles).
    Pt,
}

#[derive(Args, Debug, Clone)]
pub struct RenderArgs {
    /// The scene: a .gltf (with its buffers and images) or a .glb file.
    pub scene: PathBuf,
    /// Output EXR; the PNG preview goes beside it with the same stem.
    #[arg(long)]
    pub out: PathBuf,
    /// Image width in pixels [default: 512, or from --height and the camera's aspect ratio].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub width: Option<u32>,
    /// Image height in pixels [default: from the width and the camera's aspect ratio].
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=65536))]
    pub height: Option<u32>,
    #[arg(long, value_enum, default_value_t = Integrator::Pt)]
    pub integrator: Integrator,
    /// Samples per pixel (pt).
    #[arg(long, default_value_t = 64, value_parser = clap::value_parser!(u32).range(1..=1_048_576))]
    pub spp: u32,
    /// Seed of every random number of the render.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Largest number of scattering events per path; 0 = unbounded (Russian roulette).
    #[arg(long, default_value_t = 0)]
    pub max_depth: u32,
    /// Local worker processes to spawn [default: one per core].
    #[arg(long, conflicts_with = "connect", value_parser = clap::value_parser!(u32).range(1..=1024))]
    pub workers: Option<u32>,
    /// Use running workers instead of spawning local ones: host:port,...
    #[arg(long, value_delimiter = ',', num_args = 1..)]
    pub connect: Vec<String>,
    /// Side of the square tiles handed to workers, in pixels.
    #[arg(long, default_value_t = 32, value_parser = clap::value_parser!(u32).range(1..=4096))]
    pub tile_size: u32,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}
