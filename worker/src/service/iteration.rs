//! The SPPM/PPM state of a worker: the current iteration's visible points
//! and their grid.

use super::convert::{self, IterationJob};
use crate::integrators::sppm::{self, IterationPoints, SppmSettings};
use crate::sampling::{Purpose, Stream};
use crate::scene::Scene;
use sppm_proto::pb;
use std::sync::{Arc, Mutex};
use tonic::Status;

struct Current {
    scene_hash: [u8; 32],
    iteration: u64,
    settings: SppmSettings,
    scene: Arc<Scene>,
    points: IterationPoints,
}

#[derive(Clone, Default)]
pub struct SppmState {
    current: Arc<Mutex<Option<Arc<Current>>>>,
}

impl SppmState {
    pub async fn begin(
        &self,
        scene: Arc<Scene>,
        job: IterationJob,
    ) -> Result<pb::IterationReply, Status> {
        let start = std::time::Instant::now();
        let s = job.settings;
        let this = self.clone();
        let reply = tokio::task::spawn_blocking(move || {
            // Motion blur: this iteration's one shutter time.
            let scene = match job.shutter {
                Some((open, close)) if scene.is_animated() => {
                    let u =
                        Stream::new(s.seed, Purpose::Shutter, job.iteration, 0).next_f32() as f64;
                    scene.at_time((open + (close - open) * u) as f32)
                }
                _ => scene,
            };
            let (points, ld) = sppm::camera_pass(
                &scene,
                &s,
                job.camera_iteration,
                job.iteration,
                job.ld_rows.clone(),
            );
            let visible_points = points.len() as u32;
            let current = Current {
                scene_hash: job.scene_hash,
                iteration: job.iteration,
                settings: s,
                scene,
                points: IterationPoints::new(Arc::new(points), &job.radii),
            };
            *this.current.lock().unwrap() = Some(Arc::new(current));
            pb::IterationReply {
                iteration: job.iteration,
                ld: sppm_proto::codec::pack_f32(&ld),
                visible_points,
                seconds: start.elapsed().as_secs_f64(),
            }
        })
        .await
        .map_err(|e| Status::internal(format!("camera pass failed: {e}")))?;
        Ok(reply)
    }

    pub async fn trace(
        &self,
        hash: [u8; 32],
        iteration: u64,
        first: u64,
        count: u32,
    ) -> Result<pb::PhotonDeltas, Status> {
        let start = std::time::Instant::now();
        let current = self
            .current
            .lock()
            .unwrap()
            .clone()
            .filter(|c| c.scene_hash == hash && c.iteration == iteration)
            .ok_or_else(|| {
                Status::failed_precondition(format!(
                    "iteration {iteration} of that scene is not current here"
                ))
            })?;
        let mut msg = tokio::task::spawn_blocking(move || {
            let d = sppm::trace_batch(
                &current.scene,
                &current.points,
                &current.settings,
                iteration,
                first,
                count,
            );
            convert::deltas_message(d, iteration, first, count)
        })
        .await
        .map_err(|e| Status::internal(format!("photon pass failed: {e}")))?;
        msg.seconds = start.elapsed().as_secs_f64();
        Ok(msg)
    }
}
