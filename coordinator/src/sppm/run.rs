//! The SPPM / PPM iteration loop on the coordinator: broadcast the radii,
//! let every worker make its visible points, hand out the seeded photon
//! batches, merge their deltas, write snapshots.

use super::{Deltas, Regions};
use crate::cluster::{Client, Cluster, ClusterError, Share};
use crate::settings::ProgressiveSettings;
use sppm_proto::{codec, pb};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Which iterations get a snapshot: every `k`, or pbrt's 1, 2, 4 ... 64,
/// then every 64.
pub fn snapshot_due(iterations_done: u64, every: Option<u64>) -> bool {
    match every {
        Some(0) => false,
        Some(k) => iterations_done.is_multiple_of(k),
        None => {
            if iterations_done <= 64 {
                iterations_done.is_power_of_two()
            } else {
                iterations_done.is_multiple_of(64)
            }
        }
    }
}

/// Steps 1-2: every live worker makes the iteration's visible points; each
/// returns the Ld of its share of the rows. The cluster repeats the
/// broadcast without a worker that fails, so every row's Ld is counted
/// exactly once.
async fn camera_pass(
    cluster: &mut Cluster,
    s: &ProgressiveSettings,
    regions: &Regions,
    iteration: u64,
) -> Result<(Vec<(u32, Vec<f32>)>, f64), ClusterError> {
    let radii = codec::pack_f32(&regions.radii_f32());
    let scene_hash = cluster.scene_hash();
    let request = |share: Share| {
        let (first, end) = share.rows(s.height);
        pb::IterationRequest {
            scene_hash: scene_hash.to_vec().into(),
            width: s.width,
            height: s.height,
            seed: s.seed,
            iteration,
            camera_iteration: if s.ppm { 0 } else { iteration },
            kernel: if s.disk_kernel {
                pb::Kernel::Disk as i32
            } else {
                pb::Kernel::Smooth as i32
            },
            max_depth: s.max_depth,
            radii: radii.clone(),
            ld_first_row: first,
            ld_rows: end - first,
            aperture_radius: s.aperture_radius,
            focus_distance: s.focus_distance,
            shutter_open: s.shutter.map(|t| t.0),
            shutter_close: s.shutter.map(|t| t.1),
        }
    };
    let width = s.width;
    let call = move |mut client: Client, req: pb::IterationRequest| async move {
        let (first, rows) = (req.ld_first_row, req.ld_rows);
        let r = client.begin_iteration(req).await?.into_inner();
        let n = rows as usize * width as usize * 3;
        let ld = codec::unpack_non_negative(&r.ld, "direct light", n)?;
        Ok(((first, ld), 0, r.seconds))
    };
    cluster.broadcast("camera pass", request, true, call).await
}

/// Step 3: the seeded batches of `iteration`, to whichever worker is free;
/// the deltas come back in batch order, with the workers' own seconds.
async fn photon_pass(
    cluster: &mut Cluster,
    s: &ProgressiveSettings,
    iteration: u64,
) -> Result<(Vec<Deltas>, f64), ClusterError> {
    let pixels = s.width as usize * s.height as usize;
    let batch = s.batch as u64;
    let jobs: Vec<(u64, u32)> = (0..s.photons_per_iteration)
        .step_by(batch as usize)
        .map(|first| (first, batch.min(s.photons_per_iteration - first) as u32))
        .collect();
    let scene_hash = cluster.scene_hash();
    let call = move |mut client: Client, (first, count): (u64, u32)| async move {
        let req = pb::PhotonBatch {
            scene_hash: scene_hash.to_vec().into(),
            iteration,
            first,
            count,
        };
        let r = client.trace_photons(req).await?.into_inner();
        let d = Deltas::check(&r, iteration, first, count, pixels)?;
        Ok((d, count as u64, r.seconds))
    };
    cluster
        .run_jobs("photon batch", jobs, call, Arc::new(|_| {}))
        .await
}

/// What one iteration cost, measured on the coordinator: the scaling
/// benchmark's raw figures.
#[derive(Clone, Debug, Default)]
pub struct IterationCost {
    /// Workers at the start of the iteration.
    pub workers: usize,
    pub batches: usize,
    /// The workers' own seconds, summed over workers: camera pass, batches.
    pub camera_busy: f64,
    pub photon_busy: f64,
    /// The coordinator's merge: deltas, radius reduction, error statistics.
    pub merge: f64,
    /// Bytes on the worker sockets during the iteration (to / from workers).
    pub sent: u64,
    pub received: u64,
}

/// Where and how often to checkpoint, and the flag that asks for a stop.
pub struct Persistence {
    pub checkpoint: Option<(std::path::PathBuf, u64)>,
    pub identity: crate::sppm::checkpoint::Identity,
    pub stop: Arc<std::sync::atomic::AtomicBool>,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Cluster(#[from] ClusterError),
    #[error(transparent)]
    Checkpoint(#[from] crate::sppm::checkpoint::CheckpointError),
}

/// Resolves once `flag` is raised.
async fn raised(flag: &std::sync::atomic::AtomicBool) {
    while !flag.load(std::sync::atomic::Ordering::SeqCst) {
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Runs the iterations from `regions` (fresh, or a resumed checkpoint) up
/// to `s.iterations`; `on_iteration(regions, elapsed, live workers, cost)` is
/// called after each merge (snapshots, progress, the error target) and
/// ends the render when it returns true. Returns early, checkpointed, when
/// `stop` is raised (the bool says so).
pub async fn run(
    cluster: &mut Cluster,
    s: &ProgressiveSettings,
    mut regions: Regions,
    persist: &Persistence,
    mut on_iteration: impl FnMut(&Regions, Duration, usize, &IterationCost) -> bool,
) -> Result<(Regions, bool), RunError> {
    let start = Instant::now();
    for iteration in regions.iterations..s.iterations {
        // One attempt at the iteration; if every worker is lost on the
        // way, a listening coordinator waits for one to join and starts the
        // iteration again (nothing of the failed attempt is kept).
        let (ld, batches, mut cost) = loop {
            cluster.refresh().await;
            if cluster.live() == 0 && cluster.listening() {
                eprintln!(
                    "sppm: no worker left; waiting for one to join (Ctrl-C stops, checkpointed)"
                );
                tokio::select! {
                    _ = cluster.joining() => continue,
                    _ = raised(&persist.stop) => {
                        if let Some((path, _)) = &persist.checkpoint {
                            crate::sppm::checkpoint::save(path, &persist.identity, &regions)?;
                        }
                        return Ok((regions, true));
                    }
                }
            }
            let live = cluster.live();
            let bytes_before = cluster.traffic();
            let attempt = async {
                let (ld, camera_busy) = camera_pass(cluster, s, &regions, iteration).await?;
                let (batches, photon_busy) = photon_pass(cluster, s, iteration).await?;
                Ok::<_, ClusterError>((ld, batches, camera_busy, photon_busy))
            };
            match attempt.await {
                Ok((ld, batches, camera_busy, photon_busy)) => {
                    let after = cluster.traffic();
                    let cost = IterationCost {
                        workers: live,
                        batches: batches.len(),
                        camera_busy,
                        photon_busy,
                        merge: 0.0,
                        sent: after.0 - bytes_before.0,
                        received: after.1 - bytes_before.1,
                    };
                    break (ld, batches, cost);
                }
                Err(ClusterError::NoWorkers(m)) if cluster.listening() => {
                    tracing::warn!(message = %m, "iteration lost its workers; retrying it");
                }
                Err(e) => return Err(e.into()),
            }
        };
        for (first, rows) in &ld {
            regions.add_ld(*first, rows);
        }

        // Step 4: merge, in batch order.
        let t2 = Instant::now();
        regions.merge_iteration(&batches, s.photons_per_iteration);
        cost.merge = t2.elapsed().as_secs_f64();
        let elapsed = start.elapsed();
        let reached = on_iteration(&regions, elapsed, cluster.live(), &cost);
        let stop = persist.stop.load(std::sync::atomic::Ordering::SeqCst);
        let last = reached
            || regions.iterations == s.iterations
            || s.time_limit.is_some_and(|t| elapsed >= t);
        if let Some((path, every)) = &persist.checkpoint
            && (stop || last || regions.iterations.is_multiple_of(*every))
        {
            crate::sppm::checkpoint::save(path, &persist.identity, &regions)?;
        }
        if stop {
            return Ok((regions, true));
        }
        if last {
            break;
        }
    }
    Ok((regions, false))
}
