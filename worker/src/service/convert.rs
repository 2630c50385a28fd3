//! The checks every integrator's requests share (scene hash, image size,
//! tile, samples per pixel, lens). Each integrator's own conversions,
//! checked with `TryFrom`, sit beside its RPCs (`pt`, `sppm`, `pm`): a
//! request that fails there never reaches the integrators.

use crate::integrators::Tile;
use crate::integrators::pt::PtSettings;
use sppm_proto::iteration::{Lens, SettingsError, check_size};
use sppm_proto::pb;

/// Largest samples per pixel accepted in one tile request.
pub const MAX_SPP: u32 = 1 << 20;

/// Why a request was refused; becomes `INVALID_ARGUMENT`.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RequestError {
    #[error("scene_hash must be 32 bytes, got {0}")]
    Hash(usize),
    /// The image's size or the lens, checked as an iteration's are.
    #[error(transparent)]
    Settings(#[from] SettingsError),
    #[error("tile [{0}, {1}) x [{2}, {3}) is empty or outside the {4}x{5} image")]
    Tile(u32, u32, u32, u32, u32, u32),
    #[error("spp {0} is not within 1..={MAX_SPP}")]
    Spp(u32),
    #[error("integrator {0} is not a tiled integrator this worker knows")]
    Integrator(i32),
}

pub fn scene_hash(bytes: &[u8]) -> Result<[u8; 32], RequestError> {
    bytes
        .try_into()
        .map_err(|_| RequestError::Hash(bytes.len()))
}

/// The image and camera settings of a checked tile request (the path
/// tracer's; photon mapping's camera side is the same).
pub fn camera_settings(r: &pb::TileRequest, lens: Lens) -> PtSettings {
    PtSettings {
        width: r.width,
        height: r.height,
        spp: r.spp,
        seed: r.seed,
        max_depth: r.max_depth,
        lens,
    }
}

/// The checks every tile request shares: hash, image size, rectangle,
/// samples per pixel and lens.
pub fn tile_frame(r: &pb::TileRequest) -> Result<([u8; 32], Tile, Lens), RequestError> {
    let scene_hash = scene_hash(&r.scene_hash)?;
    let (w, h) = (r.width, r.height);
    check_size(w, h)?;
    if r.x0 >= r.x1 || r.y0 >= r.y1 || r.x1 > w || r.y1 > h {
        return Err(RequestError::Tile(r.x0, r.x1, r.y0, r.y1, w, h));
    }
    if !(1..=MAX_SPP).contains(&r.spp) {
        return Err(RequestError::Spp(r.spp));
    }
    let tile = Tile {
        x0: r.x0,
        y0: r.y0,
        x1: r.x1,
        y1: r.y1,
    };
    Ok((
        scene_hash,
        tile,
        Lens::checked(r.aperture_radius, r.focus_distance)?,
    ))
}
