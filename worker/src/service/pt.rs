//! The path tracer's RPC, and the denoiser's guides' (`--aovs`), which take
//! the same camera settings: a checked tile request, rendered on a
//! blocking thread.

use super::convert::{RequestError, camera_settings, tile_frame};
use crate::integrators::Tile;
use crate::integrators::aov;
use crate::integrators::pt::{self, PtSettings};
use crate::scene::Scene;
use sppm_proto::pb;
use std::sync::Arc;
use tonic::Status;

/// A checked tile request.
#[derive(Clone, Copy, Debug)]
pub struct TileJob {
    pub scene_hash: [u8; 32],
    pub settings: PtSettings,
    pub tile: Tile,
    /// The guides ([`aov::CHANNELS`] floats a pixel), not radiance.
    pub aov: bool,
}

impl TryFrom<&pb::TileRequest> for TileJob {
    type Error = RequestError;

    fn try_from(r: &pb::TileRequest) -> Result<Self, Self::Error> {
        let aov = match pb::TileIntegrator::try_from(r.integrator) {
            Ok(pb::TileIntegrator::Pt) => false,
            Ok(pb::TileIntegrator::Aov) => true,
            _ => return Err(RequestError::Integrator(r.integrator)),
        };
        let (scene_hash, tile, lens) = tile_frame(r)?;
        Ok(TileJob {
            scene_hash,
            settings: camera_settings(r, lens),
            tile,
            aov,
        })
    }
}

/// Renders the tile of `job`: its radiance (or guides) and the samples
/// dropped as non-finite.
pub async fn render(scene: Arc<Scene>, job: TileJob) -> Result<(Vec<f32>, u64), Status> {
    let (mut guard, cancel) = super::CancelOnDrop::new();
    let tile = tokio::task::spawn_blocking(move || match job.aov {
        false => pt::render_tile_until(&scene, &job.settings, job.tile, &cancel),
        true => aov::render_tile_until(&scene, &job.settings, job.tile, &cancel),
    })
    .await
    .map_err(|e| Status::internal(format!("tile rendering failed: {e}")))?;
    guard.disarm();
    tile.ok_or_else(|| Status::cancelled("the tile's call was cancelled"))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::service::convert::RequestError;
    use sppm_proto::iteration::SettingsError;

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
        assert!(!TileJob::try_from(&request()).unwrap().aov);
        let mut r = request();
        r.integrator = pb::TileIntegrator::Aov as i32;
        assert!(TileJob::try_from(&r).unwrap().aov);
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
            Err(RequestError::Settings(SettingsError::Size(0, 32)))
        ));
        // Sides within bounds whose product is not: a tile of 65536 x
        // 32768 allocated 25.7 GB, and 65536 x 65536 overflowed a u32
        // pixel count into an empty image.
        for (w, h) in [(65536, 32768), (65536, 65536), (1 << 13, (1 << 12) + 1)] {
            let mut r = request();
            (r.width, r.height, r.x1, r.y1) = (w, h, w, h);
            assert_eq!(
                TileJob::try_from(&r).unwrap_err(),
                RequestError::Settings(SettingsError::Size(w, h))
            );
        }
        let mut r = request();
        (r.width, r.height, r.x1, r.y1) = (1 << 13, 1 << 12, 1 << 13, 1 << 12);
        assert!(
            TileJob::try_from(&r).is_ok(),
            "2^25 pixels is the largest image"
        );
        let mut r = request();
        r.focus_distance = Some(0.0);
        assert!(matches!(
            TileJob::try_from(&r),
            Err(RequestError::Settings(SettingsError::Lens(..)))
        ));
        let mut r = request();
        r.integrator = 0;
        assert_eq!(
            TileJob::try_from(&r).unwrap_err(),
            RequestError::Integrator(0)
        );
    }
}
