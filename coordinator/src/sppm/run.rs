//! The SPPM / PPM iteration loop on the coordinator: broadcast the radii,
//! let every worker make its visible points, hand out the seeded photon
//! batches, merge their deltas, write snapshots.

use super::{Deltas, Regions};
use crate::pool::{Client, WorkerConn};
use crate::schedule::{self, Deadline, Fault, Health, ScheduleError, WorkerStats};
use sppm_proto::pb;
use std::sync::Arc;
use std::time::{Duration, Instant};

/// The settings of a progressive render.
#[derive(Clone, Debug)]
pub struct ProgressiveSettings {
    /// PPM: the visible points of iteration 0 are kept for every iteration.
    pub ppm: bool,
    pub width: u32,
    pub height: u32,
    pub seed: u64,
    pub iterations: u64,
    pub photons_per_iteration: u64,
    /// Photons per batch: fixed, so the sums (and the image) do not depend
    /// on how many workers there are.
    pub batch: u32,
    pub time_limit: Option<Duration>,
    pub alpha: f64,
    pub initial_radius: f64,
    pub max_depth: u32,
    /// Lens overrides (aperture radius, focus distance).
    pub aperture_radius: Option<f32>,
    pub focus_distance: Option<f32>,
    /// Shutter interval (animation seconds) for motion blur.
    pub shutter: Option<(f64, f64)>,
    pub deadline: Deadline,
    /// The disk kernel instead of the smooth one (no bias estimate).
    pub disk_kernel: bool,
}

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

fn f32_bytes(v: &[f32]) -> bytes::Bytes {
    v.iter()
        .flat_map(|x| x.to_le_bytes())
        .collect::<Vec<u8>>()
        .into()
}

fn ld_of(reply: &pb::IterationReply, rows: u32, width: u32) -> Result<Vec<f32>, String> {
    let n = rows as usize * width as usize * 3;
    if reply.ld.len() != n * 4 {
        return Err(format!(
            "sent {} bytes of direct light for {n} values",
            reply.ld.len()
        ));
    }
    let v: Vec<f32> = reply
        .ld
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    if let Some(x) = v.iter().find(|x| !x.is_finite() || **x < 0.0) {
        return Err(format!(
            "sent direct light {x}, which is not finite and non-negative"
        ));
    }
    Ok(v)
}

/// Steps 1-2: every live worker makes the iteration's visible points; each
/// returns the Ld of its share of the rows. A worker that fails is
/// retired and the broadcast is repeated with the others, so every row's
/// Ld is counted exactly once.
// The iteration's whole context: splitting it into a struct would only
// move the same eight names one level down.
#[allow(clippy::too_many_arguments)]
async fn broadcast(
    workers: &mut Vec<WorkerConn>,
    scene_hash: &[u8; 32],
    s: &ProgressiveSettings,
    regions: &Regions,
    iteration: u64,
    stats: &mut [WorkerStats],
    limit: Duration,
    probation: &mut Vec<Probation>,
) -> Result<(Vec<(u32, Vec<f32>)>, f64), ScheduleError> {
    let radii = f32_bytes(&regions.radii_f32());
    loop {
        if workers.is_empty() {
            return Err(ScheduleError::NoWorkers(
                "no worker left for the camera pass".into(),
            ));
        }
        let n = workers.len() as u32;
        let mut flags = Vec::new();
        let calls = workers.iter().enumerate().map(|(w, conn)| {
            let (first, end) = (w as u32 * s.height / n, (w as u32 + 1) * s.height / n);
            let req = pb::IterationRequest {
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
            };
            let mut client = conn.client.clone();
            // A task of its own, so a stalled worker's call runs on (and
            // raises its flag when it ends) after we stop waiting for it.
            let flag = Arc::new(std::sync::atomic::AtomicBool::new(false));
            flags.push(flag.clone());
            let call = tokio::spawn(async move {
                let r = client.begin_iteration(req).await;
                flag.store(true, std::sync::atomic::Ordering::SeqCst);
                r
            });
            async move {
                let r = tokio::time::timeout(limit, call)
                    .await
                    .map_err(|_| Fault {
                        code: tonic::Code::DeadlineExceeded,
                        message: format!(
                            "camera pass missed its {:.1} s deadline",
                            limit.as_secs_f64()
                        ),
                    })?
                    .map_err(|e| Fault {
                        code: tonic::Code::Internal,
                        message: e.to_string(),
                    })?
                    .map_err(Fault::from)?
                    .into_inner();
                let ld = ld_of(&r, end - first, s.width).map_err(|message| Fault {
                    code: tonic::Code::DataLoss,
                    message,
                })?;
                Ok::<_, Fault>((first, ld, r.seconds))
            }
        });
        // Concurrently: each is an RPC to another process.
        let results = futures::future::join_all(calls.collect::<Vec<_>>()).await;
        if let Some((w, f)) = results
            .iter()
            .enumerate()
            .find_map(|(w, r)| r.as_ref().err().map(|f| (w, f.clone())))
        {
            if f.code == tonic::Code::InvalidArgument {
                return Err(ScheduleError::Refused(f.message));
            }
            tracing::warn!(worker = %workers[w].addr, message = %f.message, "camera pass failed; retiring the worker");
            if let Some(st) = stats.iter_mut().find(|st| st.addr == workers[w].addr) {
                // A stalled worker is late, not broken; its answer, if it
                // ever comes, is dropped with the abandoned call.
                if f.code == tonic::Code::DeadlineExceeded {
                    st.late += 1;
                } else {
                    st.failures += 1;
                }
            }
            let conn = workers.remove(w);
            if f.code == tonic::Code::DeadlineExceeded {
                probation.push((conn, flags[w].clone()));
            }
            continue;
        }
        let busy = results.iter().flatten().map(|(_, _, secs)| secs).sum();
        return Ok((
            results
                .into_iter()
                .flatten()
                .map(|(first, ld, _)| (first, ld))
                .collect(),
            busy,
        ));
    }
}

/// A late worker and the flag its outstanding call raises when it ends.
type Probation = (WorkerConn, Arc<std::sync::atomic::AtomicBool>);

/// Takes back the late workers whose outstanding call has ended: that
/// answer was dropped (the job went to another worker), and the worker is
/// healthy again.
fn release(
    probation: &mut Vec<Probation>,
    workers: &mut Vec<WorkerConn>,
    stats: &mut [WorkerStats],
) {
    let mut waiting = Vec::new();
    for (conn, flag) in probation.drain(..) {
        if flag.load(std::sync::atomic::Ordering::SeqCst) {
            if let Some(st) = stats.iter_mut().find(|st| st.addr == conn.addr) {
                st.dropped += 1;
            }
            tracing::info!(worker = %conn.addr, "late worker answered (answer dropped); back at work");
            workers.push(conn);
        } else {
            waiting.push((conn, flag));
        }
    }
    *probation = waiting;
}

/// Resolves once `flag` is raised.
async fn raised(flag: &std::sync::atomic::AtomicBool) {
    while !flag.load(std::sync::atomic::Ordering::SeqCst) {
        tokio::time::sleep(Duration::from_millis(100)).await;
    }
}

/// Step 3: the seeded batches of `iteration`, to whichever worker is free;
/// the deltas come back in batch order, with the workers' own seconds.
async fn photon_pass(
    workers: &mut Vec<WorkerConn>,
    scene_hash: [u8; 32],
    s: &ProgressiveSettings,
    iteration: u64,
    stats: &mut [WorkerStats],
    probation: &mut Vec<Probation>,
) -> Result<(Vec<Deltas>, f64), ScheduleError> {
    let pixels = s.width as usize * s.height as usize;
    let batch = s.batch as u64;
    let jobs: Vec<(u64, u32)> = (0..s.photons_per_iteration)
        .step_by(batch as usize)
        .map(|first| (first, batch.min(s.photons_per_iteration - first) as u32))
        .collect();
    let call = move |mut client: Client, (first, count): (u64, u32)| async move {
        let req = pb::PhotonBatch {
            scene_hash: scene_hash.to_vec().into(),
            iteration,
            first,
            count,
        };
        let r = client.trace_photons(req).await?.into_inner();
        let d = Deltas::check(&r, iteration, first, count, pixels).map_err(|message| Fault {
            code: tonic::Code::DataLoss,
            message,
        })?;
        Ok((d, count as u64, r.seconds))
    };
    let result = schedule::run(workers, jobs, call, Arc::new(|_| {}), s.deadline).await;
    let outcome = match result {
        Ok(r) => r,
        Err(e) => {
            workers.clear();
            return Err(e);
        }
    };
    // A worker that failed is retired; one still late on a call sits out
    // on probation (so it cannot stall the next camera pass) until that
    // call ends, and its answer is dropped.
    let mut alive = Vec::new();
    let busy = outcome.workers.iter().map(|(st, _)| st.seconds).sum();
    for ((conn, (st, health)), late) in workers.drain(..).zip(outcome.workers).zip(outcome.late) {
        if let Some(total) = stats.iter_mut().find(|t| t.addr == st.addr) {
            total.add(&st);
        }
        match (health, late) {
            (Health::Good, _) => alive.push(conn),
            (Health::Late, Some(flag)) => probation.push((conn, flag)),
            _ => {}
        }
    }
    *workers = alive;
    Ok((outcome.outputs, busy))
}

/// Gives joined workers the scene and takes them into the render.
async fn admit(
    joined: Vec<WorkerConn>,
    workers: &mut Vec<WorkerConn>,
    stats: &mut Vec<WorkerStats>,
    scene: &(Arc<pb::SceneBundle>, [u8; 32]),
) {
    for mut w in joined {
        match crate::pool::load_scene(&mut w, &scene.0, &scene.1).await {
            Ok(_) => {
                if !stats.iter().any(|s| s.addr == w.addr) {
                    stats.push(WorkerStats::new(&w.addr));
                }
                workers.push(w);
            }
            Err(e) => {
                tracing::warn!(worker = %w.addr, error = %e, "a joining worker could not load the scene")
            }
        }
    }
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
    /// Workers joining the render, when the coordinator listens for them.
    pub joined: Option<crate::pool::join::Joined>,
    /// The scene's bundle and hash, for joining workers.
    pub scene: (Arc<pb::SceneBundle>, [u8; 32]),
    pub checkpoint: Option<(std::path::PathBuf, u64)>,
    pub identity: crate::checkpoint::Identity,
    pub stop: Arc<std::sync::atomic::AtomicBool>,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Schedule(#[from] ScheduleError),
    #[error(transparent)]
    Checkpoint(#[from] crate::checkpoint::CheckpointError),
}

/// Runs the iterations from `regions` (fresh, or a resumed checkpoint) up
/// to `s.iterations`; `on_iteration(regions, elapsed, live workers, cost)` is
/// called after each merge (snapshots, progress, the error target) and
/// ends the render when it returns true. Returns early, checkpointed, when
/// `stop` is raised (the bool says so).
pub async fn run(
    mut workers: Vec<WorkerConn>,
    scene_hash: [u8; 32],
    s: &ProgressiveSettings,
    mut regions: Regions,
    persist: &Persistence,
    mut on_iteration: impl FnMut(&Regions, Duration, usize, &IterationCost) -> bool,
) -> Result<(Regions, Vec<WorkerStats>, bool), RunError> {
    let start = Instant::now();
    let mut stats: Vec<WorkerStats> = workers.iter().map(|w| WorkerStats::new(&w.addr)).collect();
    let mut last_broadcast: Option<Duration> = None;
    let mut probation: Vec<Probation> = Vec::new();
    for iteration in regions.iterations..s.iterations {
        // The camera pass's deadline: fixed, or 10 x the last one (at least 5 s).
        let limit = s.deadline.fixed.unwrap_or_else(|| {
            last_broadcast.map_or(s.deadline.initial, |d: Duration| {
                (d * 10).max(Duration::from_secs(5))
            })
        });
        // One attempt at the iteration; if every worker is lost on the
        // way, a listening coordinator waits for one to join and starts the
        // iteration again (nothing of the failed attempt is kept).
        let (ld, batches, mut cost) = loop {
            release(&mut probation, &mut workers, &mut stats);
            if let Some(joined) = &persist.joined {
                admit(joined.take(), &mut workers, &mut stats, &persist.scene).await;
                if workers.is_empty() {
                    eprintln!(
                        "sppm: no worker left; waiting for one to join (Ctrl-C stops, checkpointed)"
                    );
                    tokio::select! {
                        _ = joined.wait() => continue,
                        _ = raised(&persist.stop) => {
                            if let Some((path, _)) = &persist.checkpoint {
                                crate::checkpoint::save(path, &persist.identity, &regions)?;
                            }
                            return Ok((regions, stats, true));
                        }
                    }
                }
            }
            let t0 = Instant::now();
            let live = workers.len();
            let wires: Vec<_> = workers.iter().map(|w| w.wire.clone()).collect();
            let bytes_before = wire_totals(&wires);
            let attempt = async {
                let (ld, camera_busy) = broadcast(
                    &mut workers,
                    &scene_hash,
                    s,
                    &regions,
                    iteration,
                    &mut stats,
                    limit,
                    &mut probation,
                )
                .await?;
                last_broadcast = Some(t0.elapsed());
                let (batches, photon_busy) = photon_pass(
                    &mut workers,
                    scene_hash,
                    s,
                    iteration,
                    &mut stats,
                    &mut probation,
                )
                .await?;
                Ok::<_, ScheduleError>((ld, batches, camera_busy, photon_busy))
            };
            match attempt.await {
                Ok((ld, batches, camera_busy, photon_busy)) => {
                    let after = wire_totals(&wires);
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
                Err(ScheduleError::NoWorkers(m)) if persist.joined.is_some() => {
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
        let reached = on_iteration(&regions, elapsed, workers.len(), &cost);
        let stop = persist.stop.load(std::sync::atomic::Ordering::SeqCst);
        let last = reached
            || regions.iterations == s.iterations
            || s.time_limit.is_some_and(|t| elapsed >= t);
        if let Some((path, every)) = &persist.checkpoint
            && (stop || last || regions.iterations.is_multiple_of(*every))
        {
            crate::checkpoint::save(path, &persist.identity, &regions)?;
        }
        if stop {
            return Ok((regions, stats, true));
        }
        if last {
            break;
        }
    }
    Ok((regions, stats, false))
}

/// (sent, received) summed over connections.
fn wire_totals(wires: &[Arc<crate::pool::wire::Wire>]) -> (u64, u64) {
    wires
        .iter()
        .map(|w| w.totals())
        .fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
}
