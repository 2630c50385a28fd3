//! The half of the tiled integrators (pt, and pm's last pass) that is
//! theirs alike: the image cut into tiles, handed out as jobs, each answer
//! checked on arrival, the image assembled. A worker that fails loses its
//! tile to the others (see [`crate::cluster`]). The path tracer's tiles
//! need nothing but the scene, so while workers may come in (joiners, or
//! workers resting after a failure) they go out in waves, and the workers
//! that came are taken in between.

use crate::cluster::jobs::CALLS_PER_WORKER;
use crate::cluster::{Client, Cluster, ClusterError, Fault};
use crate::output::Image;
use sppm_proto::{codec, pb};
use std::sync::Arc;

/// A rectangle [x0, x1) x [y0, y1).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rect {
    pub x0: u32,
    pub y0: u32,
    pub x1: u32,
    pub y1: u32,
}

impl Rect {
    /// `template` asked for this rectangle.
    pub fn request(&self, template: &pb::TileRequest) -> pb::TileRequest {
        pb::TileRequest {
            x0: self.x0,
            y0: self.y0,
            x1: self.x1,
            y1: self.y1,
            ..template.clone()
        }
    }

    pub fn pixels(&self) -> u64 {
        (self.x1 - self.x0) as u64 * (self.y1 - self.y0) as u64
    }
}

/// Row-major tiles of side `size` covering a `width` x `height` image.
pub fn tiles(width: u32, height: u32, size: u32) -> Vec<Rect> {
    let mut out = Vec::new();
    for y0 in (0..height).step_by(size as usize) {
        for x0 in (0..width).step_by(size as usize) {
            out.push(Rect {
                x0,
                y0,
                x1: (x0 + size).min(width),
                y1: (y0 + size).min(height),
            });
        }
    }
    out
}

/// Floats a pixel of a tile of `integrator`: radiance RGB, or the
/// denoiser's guides (albedo, normal, depth).
pub fn channels(integrator: i32) -> usize {
    if integrator == pb::TileIntegrator::Aov as i32 {
        AOV_CHANNELS
    } else {
        3
    }
}

/// The guides' floats a pixel (`TILE_INTEGRATOR_AOV`).
pub const AOV_CHANNELS: usize = 7;

/// Checks a worker's answer against what was asked; `Err` names the fault.
/// Radiance must be finite and non-negative; the guides (whose normals
/// are signed) finite.
pub fn check_result(r: &pb::TileResult, asked: &Rect, integrator: i32) -> Result<Vec<f32>, Fault> {
    let got = Rect {
        x0: r.x0,
        y0: r.y0,
        x1: r.x1,
        y1: r.y1,
    };
    if got != *asked {
        return Err(Fault::data_loss(format!(
            "answered tile {got:?} for {asked:?}"
        )));
    }
    let len = asked.pixels() as usize * channels(integrator);
    match channels(integrator) {
        3 => codec::unpack_non_negative(&r.rgb, "radiance", len),
        _ => codec::unpack_finite(&r.rgb, "guides", len),
    }
    .map_err(Fault::from)
}

/// Tiles handed out at once per call slot while workers may come in: 8
/// keeps the wait at a wave's end (its last tiles) near a sixteenth of it.
const WAVE_PER_SLOT: usize = 8;

/// Who may take the tiles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Takers {
    /// The workers live when the render starts (photon mapping's last
    /// pass: a newcomer has not loaded the photon maps).
    Live,
    /// Also workers that join or come back from a rest between waves.
    Newcomers,
}

/// Renders every tile of `template`'s image on the cluster. `progress` is
/// called with the samples of each finished tile.
pub async fn render(
    cluster: &mut Cluster,
    template: pb::TileRequest,
    tile_size: u32,
    takers: Takers,
    progress: Arc<dyn Fn(u64) + Send + Sync>,
) -> Result<Image, ClusterError> {
    let (width, height) = (template.width, template.height);
    let rgb = render_channels(cluster, template, tile_size, takers, progress).await?;
    Ok(Image { width, height, rgb })
}

/// [`render`], for any tile integrator: the image's [`channels`] floats a
/// pixel, row-major.
pub async fn render_channels(
    cluster: &mut Cluster,
    template: pb::TileRequest,
    tile_size: u32,
    takers: Takers,
    progress: Arc<dyn Fn(u64) + Send + Sync>,
) -> Result<Vec<f32>, ClusterError> {
    let (w, h) = (template.width, template.height);
    let n = channels(template.integrator);
    let call = Arc::new(move |mut client: Client, rect: Rect| {
        let req = rect.request(&template);
        async move {
            let r = client.render_tile(req.clone()).await?.into_inner();
            let rgb = check_result(&r, &rect, req.integrator)?;
            Ok(((rect, rgb), r.samples, r.seconds))
        }
    });
    let all = tiles(w, h, tile_size);
    let mut done = Vec::with_capacity(all.len());
    let mut next = 0;
    while next < all.len() {
        let growing = takers == Takers::Newcomers && cluster.may_grow();
        let wave = match growing {
            true => cluster.live().max(1) * CALLS_PER_WORKER * WAVE_PER_SLOT,
            false => all.len(),
        };
        let jobs = all[next..(next + wave).min(all.len())].to_vec();
        let call = call.clone();
        let call = move |c: Client, r: Rect| call(c, r);
        match cluster.run_jobs("tile", jobs, call, progress.clone()).await {
            Ok((out, _)) => {
                next += out.len();
                done.extend(out);
            }
            // Every worker lost: the wave again once one may have come.
            Err(ClusterError::NoWorkers(m)) if growing => {
                tracing::warn!(message = %m, "no worker left for the tiles; waiting for one");
            }
            Err(e) => return Err(e),
        }
        if growing && next < all.len() {
            cluster.take_newcomers().await;
        }
    }
    let mut img = vec![0f32; w as usize * h as usize * n];
    for (rect, rgb) in done {
        let tw = (rect.x1 - rect.x0) as usize;
        for row in 0..(rect.y1 - rect.y0) as usize {
            let dst = ((rect.y0 as usize + row) * w as usize + rect.x0 as usize) * n;
            img[dst..dst + tw * n].copy_from_slice(&rgb[row * tw * n..(row + 1) * tw * n]);
        }
    }
    Ok(img)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tiles_cover_the_image_once() {
        let t = tiles(70, 33, 32);
        assert_eq!(t.len(), 3 * 2);
        assert_eq!(t.iter().map(Rect::pixels).sum::<u64>(), 70 * 33);
        assert_eq!(
            t.last().unwrap(),
            &Rect {
                x0: 64,
                y0: 32,
                x1: 70,
                y1: 33
            }
        );
    }

    #[test]
    fn bad_answers_are_named() {
        let asked = Rect {
            x0: 0,
            y0: 0,
            x1: 1,
            y1: 1,
        };
        let mut r = pb::TileResult {
            x0: 0,
            y0: 0,
            x1: 1,
            y1: 1,
            rgb: codec::pack_f32(&[1.0, 2.0, 3.0]),
            samples: 1,
            seconds: 0.0,
        };
        let pt = pb::TileIntegrator::Pt as i32;
        assert_eq!(check_result(&r, &asked, pt).unwrap(), vec![1.0, 2.0, 3.0]);
        // The guides: seven floats, signed.
        let aov = pb::TileIntegrator::Aov as i32;
        assert!(check_result(&r, &asked, aov).is_err());
        let guides = [0.5, 0.5, 0.5, 0.0, -1.0, 0.0, 2.0];
        r.rgb = codec::pack_f32(&guides);
        assert_eq!(check_result(&r, &asked, aov).unwrap(), guides.to_vec());
        assert!(check_result(&r, &asked, pt).is_err(), "a negative radiance");
        r.rgb = codec::pack_f32(&[0.5, 0.5, 0.5, 0.0, f32::INFINITY, 0.0, 2.0]);
        assert!(
            check_result(&r, &asked, aov)
                .unwrap_err()
                .message
                .contains("not finite")
        );
        r.rgb = codec::pack_f32(&[1.0, f32::NAN, 3.0]);
        let message = |r: &pb::TileResult| check_result(r, &asked, pt).unwrap_err().message;
        assert!(message(&r).contains("not finite"));
        r.rgb = vec![0u8; 8].into();
        assert!(message(&r).contains("8 bytes"));
        r.x1 = 2;
        assert!(message(&r).contains("answered tile"));
    }
}
