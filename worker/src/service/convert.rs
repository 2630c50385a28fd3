//! Wire conversions of the `Worker` service, checked with `TryFrom`: a
//! request that fails here never reaches the integrators.

use crate::integrators::Tile;
use crate::integrators::pt::PtSettings;
use sppm_proto::pb;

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
}

pub fn scene_hash(bytes: &[u8]) -> Result<[u8; 32], RequestError> {
    bytes
        .try_into()
        .map_err(|_| RequestError::Hash(bytes.len()))
}

impl TryFrom<&pb::TileRequest> for TileJob {
    type Error = RequestError;

    fn try_from(r: &pb::TileRequest) -> Result<Self, Self::Error> {
        let scene_hash = scene_hash(&r.scene_hash)?;
        if r.integrator != pb::TileIntegrator::Pt as i32 {
            return Err(RequestError::Integrator(r.integrator));
        }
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
        Ok(TileJob {
            scene_hash,
            settings: PtSettings {
                width: w,
                height: h,
                spp: r.spp,
                seed: r.seed,
                max_depth: r.max_depth,
            },
            tile: Tile {
                x0: r.x0,
                y0: r.y0,
                x1: r.x1,
                y1: r.y1,
            },
        })
    }
}

/// Tile radiance as little-endian f32 bytes.
pub fn rgb_bytes(rgb: &[f32]) -> bytes::Bytes {
    let mut out = Vec::with_capacity(rgb.len() * 4);
    for v in rgb {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out.into()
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
        r.integrator = 0;
        assert_eq!(
            TileJob::try_from(&r).unwrap_err(),
            RequestError::Integrator(0)
        );
    }
}
