//! The coordinator: orchestration and statistics, no light transport.
//!
//! - [`cli`]: the command line and its defaults.
//! - [`cluster`]: the workers: spawning, connecting, joining, one queue of
//!   jobs and one broadcast, with one deadline, probation, retry and backup
//!   rule, and the bytes each socket moved. Every call to a worker goes
//!   through it; the RPCs themselves are made by the integrators' halves
//!   that know their messages (`sppm::camera`, `sppm::photons`, `pm`,
//!   `tiles`), inside the closures they hand it.
//! - [`passes`]: pt and pm to a time budget, in passes of growing sample counts.
//! - [`tiles`]: tiled integrators (pt, pm's last pass): tiles, checks and assembly.
//! - [`pm`]: classic photon mapping: photon batches into maps, the maps to every worker, the irradiance cache's levels, tiles.
//! - [`sppm`]: the SPPM/PPM region statistics, the radius reduction, the iteration loop,
//!   checkpoints (versioned, atomic snapshots of the statistics) and resuming.
//! - [`output`]: EXR and PNG preview; [`compare`]: images against references.
//! - [`bench`]: `sppm bench accuracy` (error against time) and `sppm bench scaling` (workers).
//! - [`render`]: `sppm render` from arguments to files; [`settings`]: the flags as each integrator's settings.
//! - [`live`]: what a running render shows outside: its state, as Prometheus metrics (`--metrics`) and a live status page (`--status`).
//! - [`fit`]: least-squares fits (convergence slopes) for the benchmarks and the live page.
//! - [`cpu`]: the process's own CPU time (the scaling benchmark's coordinator column).
//! - [`commands`]: one file per subcommand (render, compare, average, bench): what it prints, its exit code.

pub mod bench;
pub mod cli;
pub mod cluster;
pub mod commands;
pub mod compare;
pub mod cpu;
pub mod fit;
pub mod live;
pub mod output;
pub mod passes;
pub mod pm;
pub mod render;
pub mod settings;
pub mod sppm;
pub mod tiles;
