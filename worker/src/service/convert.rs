//! The checks every integrator's requests share (scene hash, image size,
//! tile, samples per pixel, lens). Each integrator's own conversions,
//! checked with `TryFrom`, sit beside its RPCs (`pt`, `sppm`, `pm`): a
//! request that fails there never reaches the integrators.

use crate::integrators::Tile;
use crate::integrators::pt::PtSettings;
use crate::scene::camera::Lens;
use sppm_proto::{MAX_PIXELS, pb};

/// Largest image side accepted.
pub const MAX_SIDE: u32 = 1 << 16;
/// Largest samples per pixel accepted in one tile request.
pub const MAX_SPP: u32 = 1 << 20;

/// Why a request was refused; becomes `INVALID_ARGUMENT`.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RequestError {
    #[error("scene_hash must be 32 bytes, got {0}")]
    Hash(usize),
    #[error(
        "image size {0}x{1} is not within 1..={MAX_SIDE} a side and {MAX_PIXELS} (2^25) pixels"
    )]
    Size(u32, u32),
    #[error("tile [{0}, {1}) x [{2}, {3}) is empty or outside the {4}x{5} image")]
    Tile(u32, u32, u32, u32, u32, u32),
    #[error("spp {0} is not within 1..={MAX_SPP}")]
    Spp(u32),
    #[error("integrator {0} is not a tiled integrator this worker knows")]
    Integrator(i32),
    #[error("lens: aperture_radius {0:?} must be >= 0 and focus_distance {1:?} > 0, both finite")]
    Lens(Option<f32>, Option<f32>),
}

/// Checked lens overrides.
pub fn lens(aperture: Option<f32>, focus: Option<f32>) -> Result<Lens, RequestError> {
    let ok_a = aperture.is_none_or(|a| a.is_finite() && a >= 0.0);
    let ok_f = focus.is_none_or(|f| f.is_finite() && f > 0.0);
    if !(ok_a && ok_f) {
        return Err(RequestError::Lens(aperture, focus));
    }
    Ok(Lens {
        aperture_radius: aperture,
        focus_distance: focus,
    })
}

/// An image of `w` x `h` pixels: each side within 1..=[`MAX_SIDE`], and
/// at most [`MAX_PIXELS`] in all.
pub fn image_size(w: u32, h: u32) -> Result<(), RequestError> {
    let sides = (1..=MAX_SIDE).contains(&w) && (1..=MAX_SIDE).contains(&h);
    if !sides || w as u64 * h as u64 > MAX_PIXELS {
        return Err(RequestError::Size(w, h));
    }
    Ok(())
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
    image_size(w, h)?;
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
    Ok((scene_hash, tile, lens(r.aperture_radius, r.focus_distance)?))
}
