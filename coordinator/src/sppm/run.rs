//! The SPPM / PPM iteration loop on the coordinator: broadcast the radii,
//! let every worker make its visible points, hand out the seeded photon
//! batches, take every worker's partial (until the photons are covered
//! exactly once), merge, write snapshots.
//!
//! Steps 0 to 5 of an SPPM/PPM iteration, in order: this is the loop (docs/design.md, "The iteration, step by step").

use super::Regions;
use super::camera::LdRows;
use super::camera::{camera_pass, render_id};
use super::partial::CheckedPartial;
use super::partial::signed;
use super::photons::{jobs_of, photon_pass};
use super::share::{Pass, Rule};
use crate::cluster::{Cluster, ClusterError};
use crate::settings::ProgressiveSettings;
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

/// Photons per job: `set`, or else [`default_jobs`] for the live
/// workers, at least [`MIN_JOB_PHOTONS`] and at most [`MAX_JOB_PHOTONS`].
pub fn job_photons(set: Option<u32>, photons: u64, workers: usize) -> u64 {
    match set {
        Some(b) => b.max(1) as u64,
        None => (photons / default_jobs(workers))
            .clamp(crate::settings::MIN_JOB_PHOTONS, MAX_JOB_PHOTONS),
    }
}

/// The most photons a default job gets. A job's deadline before any has
/// ended is 300 s (`cluster::Deadline`): one worker of 2 threads took
/// longer than that over two jobs of 2^24 photons at 16 points a pixel
/// (cornell-box 256 x 256, 67 M photons an iteration, about 10 us of a
/// core a photon), and went late on its first iteration. Jobs of 2^22
/// take a quarter of that.
pub const MAX_JOB_PHOTONS: u64 = 1 << 22;

/// Jobs an iteration by default: 4 a worker up to 16 workers, tapering to
/// 2 a worker (one for each call out at once, `cluster::jobs`) from 32 on.
/// Several jobs a worker let a fast worker take more of them; every job is
/// a call the coordinator makes and answers, some 40 us of its CPU in the
/// load test (`benches/HISTORY.md`), which with many workers is the part of its
/// time that grows. With 64 jobs an iteration or more, a tail of half a
/// worker's share is fine enough for the backups of stragglers.
pub fn default_jobs(workers: usize) -> u64 {
    let n = workers.max(1) as u64;
    (4 * n).min(64).max(2 * n)
}

/// What one iteration cost, measured on the coordinator: the scaling
/// benchmark's raw figures.
#[derive(Clone, Debug, Default)]
pub struct IterationCost {
    /// Workers at the start of the iteration.
    pub workers: usize,
    /// Photon jobs handed out (more than the iteration's batches when some
    /// were traced again).
    pub batches: usize,
    /// The workers' own seconds, summed over workers: camera pass, batches.
    pub camera_busy: f64,
    pub photon_busy: f64,
    /// The coordinator's merge: the partials' sums, radius reduction, error
    /// statistics.
    pub merge: f64,
    /// Wall seconds on the coordinator of each stage: the camera pass, the
    /// photon batches (all rounds), taking the partials (all rounds, with
    /// the photons they brought twice traced apart).
    pub camera_wall: f64,
    pub trace_wall: f64,
    pub take_wall: f64,
    /// The coordinator's seconds decoding and checking partials, summed
    /// over partials (within `take_wall`, several at once).
    pub check: f64,
    /// Photon ranges partials brought twice, traced again apart.
    pub apart: usize,
    /// Photons traced in the jobs the coordinator took, one copy each: the
    /// first jobs, sent with the camera pass, and the queued jobs, those of
    /// an attempt lost with its workers included (then more than merged).
    pub traced: u64,
    /// Bytes on the worker sockets during the iteration (to / from workers).
    pub sent: u64,
    pub received: u64,
    /// CPU seconds of the coordinator process over the iteration, merge
    /// included (every thread: calls, decoding, merge).
    pub cpu: f64,
    /// The camera pass was divided among the workers (`super::share`).
    pub divided: bool,
}

/// Where and how often to checkpoint, the flag that asks for a stop, and
/// the state shown outside the render (`--metrics`), if it is shown.
pub struct Persistence {
    pub checkpoint: Option<(std::path::PathBuf, u64)>,
    pub identity: crate::sppm::checkpoint::Identity,
    pub stop: Arc<std::sync::atomic::AtomicBool>,
    pub live: Option<crate::live::Live>,
}

/// The counts of the render so far into `live`: after each merge, and
/// after each checkpoint (`saved`).
fn show(
    live: &crate::live::Live,
    cluster: &Cluster,
    s: &ProgressiveSettings,
    regions: &Regions,
    photons_at_start: u64,
    cost: &IterationCost,
    saved: bool,
) {
    let (sent, received) = cluster.traffic();
    live.update(|l| {
        l.width = s.iteration.width;
        l.height = s.iteration.height;
        l.iterations = regions.iterations;
        l.iterations_total = (s.iterations != u64::MAX).then_some(s.iterations);
        l.merged = regions.photons - photons_at_start;
        l.workers = cluster.stats();
        l.live_addrs = cluster.live_addrs();
        l.live_workers = cluster.live();
        l.merge_seconds += cost.merge;
        l.traced += cost.traced;
        l.bytes_sent = sent;
        l.bytes_received = received;
        if saved {
            l.checkpoint_at = Some(Instant::now());
        }
    });
}

#[cfg(test)]
#[test]
fn jobs_are_four_per_worker_then_two_past_the_smallest() {
    assert_eq!(job_photons(Some(37), 1 << 20, 4), 37);
    assert_eq!(job_photons(None, 262_144, 1), 65_536);
    assert_eq!(job_photons(None, 262_144, 2), 32_768);
    assert_eq!(
        job_photons(None, 262_144, 16),
        crate::settings::MIN_JOB_PHOTONS
    );
    assert_eq!(job_photons(None, 256 << 20, 256), 524_288);
    assert_eq!(job_photons(None, 1 << 40, 1), MAX_JOB_PHOTONS);
    assert_eq!(job_photons(None, 100, 0), crate::settings::MIN_JOB_PHOTONS);
    let jobs: Vec<u64> = [1, 4, 16, 20, 32, 64, 256].map(default_jobs).to_vec();
    assert_eq!(jobs, [4, 16, 64, 64, 64, 128, 512]);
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
    let photons_at_start = regions.photons;
    // One for the whole render, whatever attempts an iteration takes.
    let render = render_id();
    let first = regions.iterations;
    let mut rule = Rule::new(s.camera_pass);
    // The points an iteration has: `eye_points` a region.
    let area =
        s.iteration.width as usize * s.iteration.height as usize * s.iteration.eye_points as usize;
    // The settings an iteration is traced with: `auto`'s chains join them
    // from iteration 1 if its probe chose them (also on a resume).
    let mut traced = s.clone();
    for iteration in regions.iterations..s.iterations {
        if let (Some(ch), Some(probe)) = (s.auto_chains, regions.probe)
            && iteration > 0
            && probe.chains()
        {
            traced.iteration.photon_chains = Some(ch);
        }
        let s = &traced;
        // This iteration's camera pass, and the one traced ahead for the next.
        let k = iteration - first;
        let workers = cluster.live().max(1);
        let passes = (rule.pass(k, workers, area), rule.pass(k + 1, workers, area));
        let Some((ld, partials, minus, mut cost, probe)) =
            attempt(cluster, s, &regions, (iteration, render), persist, passes).await?
        else {
            return Ok((regions, true));
        };
        if let Some(probe) = probe {
            let line = probe.describe();
            tracing::info!(
                photons = probe.photons,
                visible = probe.visible,
                chains = probe.chains(),
                "{line}"
            );
            eprintln!("sppm: {line}");
            regions.probe = Some(probe);
        }
        let pass = if cost.divided {
            Pass::Divided
        } else {
            Pass::Whole
        };
        let wall = cost.camera_wall + cost.trace_wall + cost.take_wall;
        if let Some(line) = rule.record(k, pass, wall) {
            tracing::info!("{line}");
            eprintln!("sppm: {line}");
        }
        let chose = ld.iter().any(|rows| !rows.radii.is_empty());
        for rows in &ld {
            regions.add_ld(rows.first, &rows.ld);
            regions.choose_radii(rows.first, &rows.radii);
        }
        if chose && iteration == 0 {
            let (chosen, median, at_max) = regions.radii_chosen(s.initial_radius);
            tracing::info!(
                regions = chosen,
                median_m = median,
                at_largest = at_max,
                largest_m = s.initial_radius,
                "initial radii from the pixels' footprints"
            );
        }

        // Step 4: merge.
        let t2 = Instant::now();
        let signed = signed(
            partials.iter().map(|p| &p.arrays),
            minus.iter().map(|p| &p.arrays),
        );
        regions.merge_partials(&signed, s.iteration.flux, s.photons_per_iteration);
        // The partials' memory back before the next iteration's come in.
        drop(signed);
        drop((partials, minus));
        cost.merge = t2.elapsed().as_secs_f64();
        cost.cpu += crate::cpu::process_seconds().unwrap_or(f64::NAN);
        let elapsed = start.elapsed();
        let reached = on_iteration(&regions, elapsed, cluster.live(), &cost);
        let stop = persist.stop.load(std::sync::atomic::Ordering::SeqCst);
        let last = reached
            || regions.iterations == s.iterations
            || s.time_limit.is_some_and(|t| elapsed >= t);
        let mut saved = false;
        if let Some((path, every)) = &persist.checkpoint
            && (stop || last || regions.iterations.is_multiple_of(*every))
        {
            crate::sppm::checkpoint::save(path, &persist.identity, &regions)?;
            saved = true;
        }
        if let Some(live) = &persist.live {
            show(live, cluster, s, &regions, photons_at_start, &cost, saved);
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

/// One iteration's camera and photon passes, attempted until they hold:
/// if every worker is lost on the way, a listening coordinator waits for
/// one to join and starts the iteration again (nothing of the failed
/// attempt is kept). The direct-light rows, the partials and those to take
/// out, and the cost; `None` when the render was stopped (checkpointed)
/// while it waited.
async fn attempt(
    cluster: &mut Cluster,
    s: &ProgressiveSettings,
    regions: &Regions,
    (iteration, render): (u64, u64),
    persist: &Persistence,
    passes: (Pass, Pass),
) -> Result<Option<Attempted>, RunError> {
    // Photons of the queued jobs taken, the iteration's lost attempts
    // included.
    let queued = |c: &Cluster| c.stats().iter().map(|w| w.samples).sum::<u64>();
    let queued_before = queued(cluster);
    loop {
        cluster.refresh().await;
        // Every worker resting after a failure: the iteration waits for
        // the first to be tried again.
        if cluster.live() == 0
            && let Some(due) = cluster.next_rested()
        {
            tokio::time::sleep_until(due).await;
            continue;
        }
        // No worker live, but one late (say the one worker of a render,
        // stalled past its deadline) or one may join: the iteration waits
        // for it to answer, or to join.
        let late = cluster.on_probation();
        if cluster.live() == 0 && (late || cluster.listening()) {
            if late {
                eprintln!(
                    "sppm: every worker is late; waiting for one to answer (Ctrl-C stops, checkpointed)"
                );
            } else {
                eprintln!(
                    "sppm: no worker left; waiting for one to join (Ctrl-C stops, checkpointed)"
                );
            }
            tokio::select! {
                _ = cluster.probation_ends() => continue,
                _ = cluster.joining() => continue,
                _ = raised(&persist.stop) => {
                    if let Some((path, _)) = &persist.checkpoint {
                        crate::sppm::checkpoint::save(path, &persist.identity, regions)?;
                    }
                    return Ok(None);
                }
            }
        }
        let live = cluster.live();
        let bytes_before = cluster.traffic();
        let cpu_before = crate::cpu::process_seconds();
        let attempt = async {
            let t0 = Instant::now();
            // The iteration's photons as jobs; the first of them go
            // out with the camera pass, one a worker.
            let total = s.photons_per_iteration;
            // Whole photon chains a job, so that none is traced twice.
            let grain = s.iteration.photon_chains.map_or(1, |c| c.length as u64);
            let batch = job_photons(s.batch, total, cluster.live()).next_multiple_of(grain);
            let jobs = jobs_of(&[((0, total), Vec::new())], batch);
            let on = (iteration, render);
            let camera = camera_pass(cluster, s, regions, on, &jobs, passes).await?;
            let camera_wall = t0.elapsed().as_secs_f64();
            let handed = &jobs[..camera.handed];
            let first_photons: u64 = handed.iter().map(|j| j.1 as u64).sum();
            let mut pass = photon_pass(cluster, s, iteration, batch, handed).await?;
            pass.jobs += handed.len();
            // `auto`: iteration 0's points are still on the workers.
            let probe = match (s.auto_chains, regions.probe) {
                (Some(_), None) if iteration == 0 => {
                    Some(super::sampler::probe(cluster, total).await?)
                }
                _ => None,
            };
            let traced = (camera.busy, camera_wall, first_photons, probe);
            Ok::<_, ClusterError>((camera.rows, pass, traced))
        };
        match attempt.await {
            Ok((ld, pass, (camera_busy, camera_wall, first_photons, probe))) => {
                let after = cluster.traffic();
                let cost = IterationCost {
                    workers: live,
                    batches: pass.jobs,
                    camera_busy,
                    photon_busy: pass.busy,
                    merge: 0.0,
                    camera_wall,
                    trace_wall: pass.trace_wall,
                    take_wall: pass.take_wall,
                    check: pass.check_wall,
                    apart: pass.apart_ranges,
                    traced: first_photons + queued(cluster) - queued_before,
                    sent: after.0 - bytes_before.0,
                    received: after.1 - bytes_before.1,
                    cpu: -cpu_before.unwrap_or(f64::NAN),
                    divided: passes.0 == Pass::Divided,
                };
                return Ok(Some((ld, pass.partials, pass.minus, cost, probe)));
            }
            Err(ClusterError::NoWorkers(m))
                if cluster.listening()
                    || cluster.next_rested().is_some()
                    || cluster.on_probation() =>
            {
                tracing::warn!(message = %m, "iteration lost its workers; retrying it");
            }
            Err(e) => return Err(e.into()),
        }
    }
}

/// What an attempt at an iteration brought: the direct-light rows, the
/// partials, those to take out of them, what it cost, and `auto`'s probe
/// (iteration 0).
type Attempted = (
    Vec<LdRows>,
    Vec<CheckedPartial>,
    Vec<CheckedPartial>,
    IterationCost,
    Option<super::sampler::Probe>,
);
