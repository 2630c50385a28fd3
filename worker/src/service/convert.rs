//! Wire conversions of the `Worker` service, checked with `TryFrom`: a
//! request that fails here never reaches the integrators.

use crate::integrators::Tile;
use crate::integrators::pt::PtSettings;
use crate::scene::camera::Lens;
use sppm_proto::{codec, pb};

/// Largest image side accepted.
pub const MAX_SIDE: u32 = 1 << 16;
/// Largest samples per pixel accepted in one tile request.
pub const MAX_SPP: u32 = 1 << 20;

/// A checked tile request.
#[derive(Clone, Copy, Debug)]
pub struct TileJob {
    pub scene_hash: [u8; 32],
    pub settings: PtSettings,
    pub tile: Tile,
}

/// Why a request was refused; becomes `INVALID_ARGUMENT`.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum RequestError {
    #[error("scene_hash must be 32 bytes, got {0}")]
    Hash(usize),
    #[error("image size {0}x{1} is not within 1..={MAX_SIDE}")]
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

pub fn scene_hash(bytes: &[u8]) -> Result<[u8; 32], RequestError> {
    bytes
        .try_into()
        .map_err(|_| RequestError::Hash(bytes.len()))
}

/// The checks every tile request shares: hash, image size, rectangle,
/// samples per pixel and lens.
pub fn tile_frame(r: &pb::TileRequest) -> Result<([u8; 32], Tile, Lens), RequestError> {
    let scene_hash = scene_hash(&r.scene_hash)?;
    let (w, h) = (r.width, r.height);
    if !(1..=MAX_SIDE).contains(&w) || !(1..=MAX_SIDE).contains(&h) {
        return Err(RequestError::Size(w, h));
    }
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

impl TryFrom<&pb::TileRequest> for TileJob {
    type Error = RequestError;

    fn try_from(r: &pb::TileRequest) -> Result<Self, Self::Error> {
        if r.integrator != pb::TileIntegrator::Pt as i32 {
            return Err(RequestError::Integrator(r.integrator));
        }
        let (scene_hash, tile, lens) = tile_frame(r)?;
        Ok(TileJob {
            scene_hash,
            settings: PtSettings {
                width: r.width,
                height: r.height,
                spp: r.spp,
                seed: r.seed,
                max_depth: r.max_depth,
                lens,
            },
            tile,
        })
    }
}

/// Largest photon batch accepted.
pub const MAX_BATCH: u32 = 1 << 24;

/// A checked `BeginIteration`.
#[derive(Clone, Debug)]
pub struct IterationJob {
    pub scene_hash: [u8; 32],
    pub settings: crate::integrators::sppm::SppmSettings,
    pub iteration: u64,
    pub camera_iteration: u64,
    pub radii: Vec<f32>,
    pub ld_rows: std::ops::Range<u32>,
    /// Animation-time interval of the shutter.
    pub shutter: Option<(f64, f64)>,
}

/// Why an SPPM request was refused; becomes `INVALID_ARGUMENT`.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum SppmRequestError {
    #[error(transparent)]
    Request(#[from] RequestError),
    #[error(transparent)]
    Radii(#[from] sppm_proto::codec::CodecError),
    #[error("direct-light rows [{0}, {0} + {1}) are outside the image's {2} rows")]
    Rows(u32, u32, u32),
    #[error("photon count {0} is not within 1..={MAX_BATCH}")]
    Count(u32),
    #[error("camera iteration {0} is later than iteration {1}")]
    CameraIteration(u64, u64),
    #[error("shutter ({0:?}, {1:?}) must give both times, finite, open <= close")]
    Shutter(Option<f64>, Option<f64>),
    #[error("kernel {0} is unknown")]
    Kernel(i32),
}

impl TryFrom<&pb::IterationRequest> for IterationJob {
    type Error = SppmRequestError;

    fn try_from(r: &pb::IterationRequest) -> Result<Self, Self::Error> {
        let scene_hash = scene_hash(&r.scene_hash)?;
        let (w, h) = (r.width, r.height);
        if !(1..=MAX_SIDE).contains(&w) || !(1..=MAX_SIDE).contains(&h) {
            return Err(RequestError::Size(w, h).into());
        }
        let radii = codec::unpack_non_negative(&r.radii, "radii", w as usize * h as usize)?;
        if r.ld_first_row
            .checked_add(r.ld_rows)
            .is_none_or(|end| end > h)
        {
            return Err(SppmRequestError::Rows(r.ld_first_row, r.ld_rows, h));
        }
        if r.camera_iteration > r.iteration {
            return Err(SppmRequestError::CameraIteration(
                r.camera_iteration,
                r.iteration,
            ));
        }
        let shutter = match (r.shutter_open, r.shutter_close) {
            (None, None) => None,
            (Some(a), Some(b)) if a.is_finite() && b.is_finite() && a <= b => Some((a, b)),
            (a, b) => return Err(SppmRequestError::Shutter(a, b)),
        };
        Ok(IterationJob {
            shutter,
            scene_hash,
            settings: crate::integrators::sppm::SppmSettings {
                width: w,
                height: h,
                seed: r.seed,
                max_depth: r.max_depth,
                lens: lens(r.aperture_radius, r.focus_distance)?,
                kernel: match pb::Kernel::try_from(r.kernel) {
                    Ok(pb::Kernel::Smooth) => crate::integrators::sppm::Kernel::Smooth,
                    Ok(pb::Kernel::Disk) => crate::integrators::sppm::Kernel::Disk,
                    Err(_) => return Err(SppmRequestError::Kernel(r.kernel)),
                },
            },
            iteration: r.iteration,
            camera_iteration: r.camera_iteration,
            radii,
            ld_rows: r.ld_first_row..r.ld_first_row + r.ld_rows,
        })
    }
}

/// A checked `TracePhotons`.
pub fn photon_batch(r: &pb::PhotonBatch) -> Result<([u8; 32], u64, u64, u32), SppmRequestError> {
    let hash = scene_hash(&r.scene_hash)?;
    if !(1..=MAX_BATCH).contains(&r.count) {
        return Err(SppmRequestError::Count(r.count));
    }
    Ok((hash, r.iteration, r.first, r.count))
}

/// A batch's deltas on the wire.
pub fn deltas_message(
    d: crate::integrators::sppm::Deltas,
    iteration: u64,
    first: u64,
    count: u32,
) -> pb::PhotonDeltas {
    let arrays = codec::DeltaArrays {
        regions: d.regions,
        phi: d.phi,
        m: d.m,
        bias: d.bias,
    };
    arrays.encode(iteration, first, count)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn request() -> pb::TileRequest {
        pb::TileRequest {
            scene_hash: vec![0u8; 32].into(),
            integrator: pb::TileIntegrator::Pt as i32,
            width: 64,
            height: 32,
            x0: 0,
            y0: 0,
            x1: 32,
            y1: 32,
            spp: 4,
            seed: 1,
            max_depth: 0,
            aperture_radius: None,
            focus_distance: None,
            ..Default::default()
        }
    }

    #[test]
    fn good_requests_pass_and_bad_ones_are_named() {
        assert!(TileJob::try_from(&request()).is_ok());
        let mut r = request();
        r.scene_hash = vec![1u8; 3].into();
        assert_eq!(TileJob::try_from(&r).unwrap_err(), RequestError::Hash(3));
        let mut r = request();
        r.y1 = 33;
        assert!(matches!(TileJob::try_from(&r), Err(RequestError::Tile(..))));
        let mut r = request();
        r.x0 = 32;
        assert!(matches!(TileJob::try_from(&r), Err(RequestError::Tile(..))));
        let mut r = request();
        r.spp = 0;
        assert_eq!(TileJob::try_from(&r).unwrap_err(), RequestError::Spp(0));
        let mut r = request();
        r.width = 0;
        assert!(matches!(
            TileJob::try_from(&r),
            Err(RequestError::Size(0, 32))
        ));
        let mut r = request();
        r.focus_distance = Some(0.0);
        assert!(matches!(TileJob::try_from(&r), Err(RequestError::Lens(..))));
        let mut r = request();
        r.integrator = 0;
        assert_eq!(
            TileJob::try_from(&r).unwrap_err(),
            RequestError::Integrator(0)
        );
    }
}
