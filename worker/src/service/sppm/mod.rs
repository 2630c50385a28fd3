//! The SPPM/PPM RPCs: the worker's state between them (the current
//! iteration's visible points and their grid, its photon ranges and
//! partial). Their requests are checked in `job`.
//!
//! Steps 2 and 3 of an SPPM/PPM iteration on the worker: its RPCs (docs/design.md, "The iteration, step by step").

mod iteration;

use super::job::CameraKey;
pub use super::job::{IterationJob, SharedJob, SppmRequestError, photon_batch};
use crate::integrators::sppm::{self, IterationPoints, Partial};
use crate::sampling::{Purpose, Stream};
use crate::scene::Scene;
use iteration::{IterationState, PhotonRanges, TakenPartial, refuse_older};
use sppm_proto::{codec, pb};
use std::sync::atomic::AtomicBool;
use std::sync::{Arc, Condvar, Mutex};
use tonic::Status;

/// A camera pass traced ahead, kept for the `BeginIteration` of its key.
struct Prepared {
    key: CameraKey,
    scene: Arc<Scene>,
    points: Vec<sppm::VisiblePoint>,
    ld: Vec<f32>,
}

/// The camera pass of `job`: the scene at the iteration's shutter time,
/// the visible points, and the Ld of the job's rows.
fn camera(
    scene: Arc<Scene>,
    job: &IterationJob,
    delta: &Mutex<sppm::DeltaPixels>,
) -> (Arc<Scene>, Vec<sppm::VisiblePoint>, Vec<f32>) {
    let s = &job.settings;
    // Which pixels give more rays, from the scene at rest: any fixed
    // function of the pixel keeps the mean, and this one is then made once
    // a render even where the scene moves every iteration.
    let delta = delta.lock().unwrap().of(&scene, s, job.ld_rows.clone());
    // Motion blur: this iteration's one shutter time.
    let scene = match s.shutter {
        Some((open, close)) if scene.is_animated() => {
            let u = Stream::new(s.seed, Purpose::Shutter, job.iteration, 0).next_f32() as f64;
            scene.at_time((open + (close - open) * u) as f32)
        }
        _ => scene,
    };
    let (points, ld) = sppm::camera_pass_masked(
        &scene,
        s,
        (job.camera_iteration, job.iteration),
        job.ld_rows.clone(),
        job.point_rows(),
        delta.as_deref(),
    );
    (scene, points, ld)
}

/// A partial's sums on the wire.
fn encode(s: sppm::RegionSums, iteration: u64, ranges: &[(u64, u32)]) -> pb::PhotonPartial {
    s.encode(iteration, ranges)
}

#[derive(Clone, Default)]
pub struct SppmState {
    current: Arc<Mutex<Option<Arc<IterationState>>>>,
    /// Held while a camera pass is traced ahead, so a `BeginIteration`
    /// waits for it rather than tracing the same pass again.
    prepared: Arc<tokio::sync::Mutex<Option<Prepared>>>,
    /// A divided camera pass begun, waiting for the others' points.
    pending: Arc<Mutex<Option<Pending>>>,
    /// The pixels that see a mirror or glass first, kept across
    /// iterations of the same scene, size and lens.
    delta: Arc<Mutex<sppm::DeltaPixels>>,
}

/// An iteration just installed and its first batch, entered, to trace.
type FirstBatch = (Arc<IterationState>, (u64, u32));

/// This worker's share of a divided camera pass, answered, with what the
/// iteration is installed with once the other shares come
/// (`ShareVisiblePoints`).
struct Pending {
    job: IterationJob,
    scene: Arc<Scene>,
    points: Vec<sppm::VisiblePoint>,
    next: Option<(Arc<Scene>, IterationJob)>,
}

impl SppmState {
    /// Traces the next iteration's camera pass ahead, if `current`'s
    /// `BeginIteration` asked for it and it has not started, and keeps it;
    /// the iteration being taken and merged stays current. The slot is
    /// locked before this returns, so a `BeginIteration` that comes first
    /// waits for the pass rather than tracing it again.
    async fn trace_ahead(&self, current: &IterationState) {
        let Some((scene, job)) = current.ahead.lock().unwrap().take() else {
            return;
        };
        let mut slot = self.prepared.clone().lock_owned().await;
        let delta = self.delta.clone();
        tokio::spawn(async move {
            let key = job.camera_key();
            match tokio::task::spawn_blocking(move || camera(scene, &job, &delta)).await {
                Ok((scene, points, ld)) => {
                    *slot = Some(Prepared {
                        key,
                        scene,
                        points,
                        ld,
                    })
                }
                // `BeginIteration` traces it, and says what went wrong.
                Err(e) => tracing::warn!(error = %e, "the camera pass ahead failed"),
            }
        });
    }

    pub async fn begin(
        &self,
        scene: Arc<Scene>,
        job: IterationJob,
    ) -> Result<pb::IterationReply, Status> {
        let start = std::time::Instant::now();
        let s = job.settings;
        // A late request of an older iteration of the same render is
        // refused before it takes anything (the pass traced ahead among
        // them), and again where it would replace the current iteration.
        refuse_older(&self.current.lock().unwrap(), &job)?;
        let this = self.clone();
        let ahead = self
            .prepared
            .lock()
            .await
            .take()
            .filter(|p| p.key == job.camera_key());
        let reply = tokio::task::spawn_blocking(move || {
            let mut job = job;
            let next = job.next().map(|n| (scene.clone(), n));
            let was_ahead = ahead.is_some();
            let (scene, points, ld) = match ahead {
                Some(p) => (p.scene, p.points, p.ld),
                None => camera(scene, &job, &this.delta),
            };
            let visible_points = points.len() as u32;
            // Regions without a radius yet take their footprint's; the
            // coordinator learns them from the direct-light rows' owner.
            let traced_radii = match s.footprint {
                Some(rule) => {
                    let w = s.width as usize;
                    let rows = job.ld_rows.start as usize * w..job.ld_rows.end as usize * w;
                    sppm::choose_radii(&points, &mut job.radii, rule, rows)
                }
                None => Vec::new(),
            };
            let mut reply = pb::IterationReply {
                iteration: job.iteration,
                ld: sppm_proto::codec::pack_f32(&ld),
                radii: sppm_proto::codec::pack_f32(&traced_radii),
                visible_points,
                ahead: was_ahead,
                ..Default::default()
            };
            let first = if job.divided {
                // The grid waits for the other workers' points.
                reply.points = super::points::encode(&points).into();
                *this.pending.lock().unwrap() = Some(Pending {
                    job,
                    scene,
                    points,
                    next,
                });
                None
            } else {
                this.install(job, scene, points, next)?
            };
            reply.seconds = start.elapsed().as_secs_f64();
            Ok::<_, Status>((reply, first))
        })
        .await
        .map_err(|e| Status::internal(format!("camera pass failed: {e}")))??;
        let (reply, first) = reply;
        self.start_first(first);
        Ok(reply)
    }

    /// The first batch of an iteration just installed, traced apart.
    fn start_first(&self, first: Option<FirstBatch>) {
        if let Some((current, range)) = first {
            let this = self.clone();
            tokio::spawn(async move { this.trace_first(current, range).await });
        }
    }

    /// A divided camera pass's second step: the other workers' visible
    /// points beside this one's own (pending since its `BeginIteration`),
    /// the grid, and the first batch.
    pub async fn share(&self, shared: SharedJob) -> Result<pb::PointsShared, Status> {
        let start = std::time::Instant::now();
        let pending = {
            let mut slot = self.pending.lock().unwrap();
            match slot.take() {
                Some(p)
                    if p.job.scene_hash == shared.scene_hash
                        && p.job.iteration == shared.iteration
                        && p.job.render == shared.render =>
                {
                    p
                }
                other => {
                    *slot = other;
                    return Err(Status::failed_precondition(format!(
                        "no divided camera pass of iteration {} of that render is pending here",
                        shared.iteration
                    )));
                }
            }
        };
        let this = self.clone();
        let (reply, first) = tokio::task::spawn_blocking(move || {
            let Pending {
                mut job,
                scene,
                points,
                next,
            } = pending;
            let s = job.settings;
            let rows: Vec<(u32, u32, &[u8])> = shared
                .rows
                .iter()
                .map(|(f, n, b)| (*f, *n, &b[..]))
                .collect();
            let all = super::points::assemble(
                points,
                job.ld_rows.clone(),
                &rows,
                (s.width, s.height, s.eye_points),
            )
            .map_err(|e| Status::invalid_argument(e.to_string()))?;
            if let Some(rule) = s.footprint {
                sppm::choose_radii(&all, &mut job.radii, rule, 0..0);
            }
            job.first_batch = shared.first_batch;
            let visible_points = all.len() as u32;
            let first = this.install(job, scene, all, next)?;
            let reply = pb::PointsShared {
                iteration: shared.iteration,
                visible_points,
                seconds: start.elapsed().as_secs_f64(),
                ..Default::default()
            };
            Ok::<_, Status>((reply, first))
        })
        .await
        .map_err(|e| Status::internal(format!("building the grid failed: {e}")))??;
        self.start_first(first);
        Ok(reply)
    }

    /// Makes `job` with its `points` the current iteration (the grid
    /// built, the last iteration's partial emptied for it), its first
    /// batch entered; that batch, to trace. Blocks.
    fn install(
        &self,
        job: IterationJob,
        scene: Arc<Scene>,
        points: Vec<sppm::VisiblePoint>,
        next: Option<(Arc<Scene>, IterationJob)>,
    ) -> Result<Option<FirstBatch>, Status> {
        let s = job.settings;
        // The last iteration's partial, emptied, if nothing holds it.
        let old = {
            let mut current = self.current.lock().unwrap();
            refuse_older(&current, &job)?;
            current.take()
        };
        let partial = old
            .and_then(Arc::into_inner)
            .and_then(|c| c.partial.into_inner().ok())
            .map_or_else(
                || Partial::new(job.radii.len(), s.flux),
                |p| p.reuse(job.radii.len(), s.flux),
            );
        let current = IterationState {
            scene_hash: job.scene_hash,
            render: job.render,
            iteration: job.iteration,
            settings: s,
            scene,
            points: IterationPoints::new(Arc::new(points), &job.radii),
            regions: job.radii.len(),
            book: Mutex::new(PhotonRanges {
                in_flight: Vec::new(),
                done: Vec::new(),
                taken: None,
            }),
            partial: Mutex::new(partial),
            settled: Condvar::new(),
            ahead: Mutex::new(next),
        };
        let current = Arc::new(current);
        // Entered before the answer, so no take can miss it (the
        // iteration is fresh: nothing to overlap).
        let first = job.first_batch.map(|range| {
            current.book.lock().unwrap().in_flight.push(range);
            (current.clone(), range)
        });
        let mut slot = self.current.lock().unwrap();
        refuse_older(&slot, &job)?;
        *slot = Some(current);
        Ok(first)
    }

    fn current(&self, hash: [u8; 32], iteration: u64) -> Result<Arc<IterationState>, Status> {
        self.current
            .lock()
            .unwrap()
            .clone()
            .filter(|c| c.scene_hash == hash && c.iteration == iteration)
            .ok_or_else(|| {
                Status::failed_precondition(format!(
                    "iteration {iteration} of that scene is not current here"
                ))
            })
    }

    /// Regions (pixels) of the current iteration's image.
    pub fn regions(&self, hash: [u8; 32], iteration: u64) -> Result<usize, Status> {
        Ok(self.current(hash, iteration)?.regions)
    }

    /// Traces photons `[first, first + count)` and returns their sums,
    /// leaving the iteration's partial alone.
    pub async fn trace_apart(
        &self,
        hash: [u8; 32],
        iteration: u64,
        first: u64,
        count: u32,
    ) -> Result<pb::PhotonsTraced, Status> {
        let start = std::time::Instant::now();
        let current = self.current(hash, iteration)?;
        let sums = tokio::task::spawn_blocking(move || {
            let d = sppm::trace_batch(
                &current.scene,
                &current.points,
                &current.settings,
                (iteration, first, count),
            );
            let mut apart = Partial::new(current.regions, current.settings.flux);
            apart.add_all(&d);
            let sums = encode(apart.take()?, iteration, &[(first, count)]);
            Ok::<_, sppm::partial::Overflow>((sums, d.counts.visible))
        })
        .await
        .map_err(|e| Status::internal(format!("photon pass failed: {e}")))?
        .map_err(|e| Status::out_of_range(e.to_string()))?;
        Ok(pb::PhotonsTraced {
            iteration,
            first,
            count,
            seconds: start.elapsed().as_secs_f64(),
            sums: Some(sums.0),
            visible: sums.1,
        })
    }

    /// Traces photons `[first, first + count)` and adds them to the
    /// iteration's partial, unless the call is cancelled first.
    pub async fn trace(
        &self,
        hash: [u8; 32],
        iteration: u64,
        first: u64,
        count: u32,
    ) -> Result<pb::PhotonsTraced, Status> {
        let start = std::time::Instant::now();
        let current = self.current(hash, iteration)?;
        let range = (first, count);
        current.enter(range)?;
        let (mut guard, cancelled) = super::CancelOnDrop::new();
        let this = current.clone();
        // Answered once traced; the sums are added after (see
        // `trace_entered`), on the blocking thread, which runs on alone.
        let (tx, rx) = tokio::sync::oneshot::channel();
        drop(tokio::task::spawn_blocking(move || {
            current.trace_entered(range, &cancelled, |ok| {
                let _ = tx.send(ok);
            })
        }));
        let Ok(true) = rx.await else {
            return Err(Status::internal(
                "photon pass failed (a panic while tracing)",
            ));
        };
        guard.disarm();
        // No other batch here: with two calls out a worker, the
        // coordinator has no job for us now (its queue is empty), so the
        // next camera pass goes on in what would be idle time until the
        // take, beside this batch's adds. A backup copy sent meanwhile
        // shares the cores with it.
        if this.alone(range) {
            self.trace_ahead(&this).await;
        }
        Ok(pb::PhotonsTraced {
            iteration,
            first,
            count,
            seconds: start.elapsed().as_secs_f64(),
            sums: None,
            visible: 0,
        })
    }

    /// The first batch of `current` (entered in `BeginIteration`), traced
    /// while the answer goes back; then, with no batch left, the next
    /// camera pass ahead. A batch that fails is not in the partial's
    /// ranges, so the coordinator has it traced again.
    async fn trace_first(&self, current: Arc<IterationState>, range: (u64, u32)) {
        let this = current.clone();
        let never = AtomicBool::new(false);
        let traced = tokio::task::spawn_blocking(move || {
            let mut ok = false;
            let idle = current.trace_entered(range, &never, |t| ok = t);
            (ok, idle)
        })
        .await;
        match traced {
            Ok((true, idle)) => {
                if idle {
                    self.trace_ahead(&this).await;
                }
            }
            _ => tracing::warn!(
                first = range.0,
                count = range.1,
                "the first batch of the iteration failed (a panic while tracing)"
            ),
        }
    }

    /// Stripe `stripe` of `stripes` (`codec::stripe_bounds`) of take
    /// `round`: at the round's first request, the partial of the batches
    /// added since the last take, once no batch is being traced (the
    /// partial starts again empty); the round's other stripes, and a
    /// request repeated, come from that same take.
    pub async fn take(
        &self,
        hash: [u8; 32],
        iteration: u64,
        (round, stripe, stripes): (u32, u32, u32),
    ) -> Result<pb::PhotonPartial, Status> {
        let start = std::time::Instant::now();
        let current = self.current(hash, iteration)?;
        let bounds = codec::stripe_bounds(current.regions, stripe, stripes).ok_or_else(|| {
            Status::invalid_argument(format!("stripe {stripe} of {stripes} does not exist"))
        })?;
        // The iteration's photons are traced: its next camera pass goes on
        // while the partials come up and are merged (if it has not started
        // already, when this worker's last batch ended).
        self.trace_ahead(&current).await;
        let mut msg = tokio::task::spawn_blocking(move || {
            let taken = {
                let book = current.book.lock().unwrap();
                let mut book = current
                    .settled
                    .wait_while(book, |b| !b.in_flight.is_empty())
                    .unwrap();
                let b = &mut *book;
                super::take::take_round(&mut b.taken, round, iteration, || {
                    let mut ranges = std::mem::take(&mut b.done);
                    ranges.sort_unstable();
                    let sums = current
                        .partial
                        .lock()
                        .unwrap()
                        .take()
                        .map_err(|e| Status::out_of_range(e.to_string()))?;
                    Ok(TakenPartial {
                        ranges: Arc::new(ranges),
                        sums: Arc::new(sums),
                    })
                })?
            };
            // Encoded outside the lock, so batches of the next round go on.
            let whole = bounds == (0, current.regions as u32);
            Ok::<_, Status>(if whole {
                taken.sums.encode(iteration, &taken.ranges)
            } else {
                taken.sums.encode_stripe(bounds, iteration, &taken.ranges)
            })
        })
        .await
        .map_err(|e| Status::internal(format!("photon partial failed: {e}")))??;
        msg.seconds = start.elapsed().as_secs_f64();
        Ok(msg)
    }
}
