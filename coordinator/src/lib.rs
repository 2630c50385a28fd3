//! The coordinator: orchestration and statistics, no light transport.
//!
//! - [`cli`]: the command line and its defaults.
//! - [`pool`]: spawning local workers, connecting, greeting, loading the scene.
//! - [`tiles`]: tiled integrators (pt): the tile queue, checks, assembly.
//! - [`output`]: EXR and PNG preview.
//! - [`render`]: `sppm render` from arguments to files.

pub mod cli;
pub mod output;
pub mod pool;
pub mod render;
pub mod tiles;
