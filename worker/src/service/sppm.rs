//! The SPPM/PPM RPCs: the worker's state between them (the current
//! iteration's visible points and their grid, its photon ranges and
//! partial). Their requests are checked in `job`.

use super::job::CameraKey;
pub use super::job::{IterationJob, SppmRequestError, photon_batch};
use crate::integrators::sppm::{self, IterationPoints, IterationSettings, Partial};
use crate::sampling::{Purpose, Stream};
use crate::scene::Scene;
use sppm_proto::{codec, pb};
use std::sync::atomic::{AtomicBool, Ordering};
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
) -> (Arc<Scene>, Vec<sppm::VisiblePoint>, Vec<f32>) {
    let s = &job.settings;
    // Motion blur: this iteration's one shutter time.
    let scene = match s.shutter {
        Some((open, close)) if scene.is_animated() => {
            let u = Stream::new(s.seed, Purpose::Shutter, job.iteration, 0).next_f32() as f64;
            scene.at_time((open + (close - open) * u) as f32)
        }
        _ => scene,
    };
    let (points, ld) = sppm::camera_pass(
        &scene,
        s,
        job.camera_iteration,
        job.iteration,
        job.ld_rows.clone(),
    );
    (scene, points, ld)
}

/// Which photon ranges of the current iteration are being traced (or
/// added) here and which are in the partial.
struct Book {
    in_flight: Vec<(u64, u32)>,
    done: Vec<(u64, u32)>,
    /// The last take, from which every stripe of its round is served.
    taken: Option<(u32, Taken)>,
}

/// A partial taken: the photon ranges it covers, their sums.
#[derive(Clone)]
struct Taken {
    ranges: Arc<Vec<(u64, u32)>>,
    sums: Arc<sppm::RegionSums>,
}

/// A partial's sums on the wire.
fn encode(s: sppm::RegionSums, iteration: u64, ranges: &[(u64, u32)]) -> pb::PhotonPartial {
    s.encode(iteration, ranges)
}

fn overlaps(a: (u64, u32), b: (u64, u32)) -> bool {
    a.0 < b.0 + b.1 as u64 && b.0 < a.0 + a.1 as u64
}

/// Raises its flag when dropped armed: the call that owns it was cancelled
/// (the coordinator took another copy's answer), so its photons must not be
/// added.
struct Cancelled(Arc<AtomicBool>, bool);

impl Drop for Cancelled {
    fn drop(&mut self) {
        if self.1 {
            self.0.store(true, Ordering::SeqCst);
        }
    }
}

struct Current {
    scene_hash: [u8; 32],
    /// `IterationRequest.render` (0: not said).
    render: u64,
    iteration: u64,
    settings: IterationSettings,
    scene: Arc<Scene>,
    points: IterationPoints,
    /// Regions (pixels) of the image.
    regions: usize,
    book: Mutex<Book>,
    /// The partial, apart from the book: a batch is added to it (some
    /// 20 ms at 512 x 512) while the next batch is entered.
    partial: Mutex<Partial>,
    /// Signalled when a batch leaves `book.in_flight`.
    settled: Condvar,
    /// The next iteration's camera pass, to trace ahead at the first take:
    /// the scene as loaded (not at this iteration's time) and its job.
    ahead: Mutex<Option<(Arc<Scene>, IterationJob)>>,
}

impl Current {
    /// Photons `range` marked as being traced here, unless they overlap
    /// photons of the iteration traced or being traced here already.
    fn enter(&self, range: (u64, u32)) -> Result<(), Status> {
        let mut book = self.book.lock().unwrap();
        if let Some(o) = book
            .in_flight
            .iter()
            .chain(&book.done)
            .find(|&&o| overlaps(o, range))
        {
            return Err(Status::failed_precondition(format!(
                "photons [{}, {}) of iteration {} overlap [{}, {}), already traced here",
                range.0,
                range.0 + range.1 as u64,
                self.iteration,
                o.0,
                o.0 + o.1 as u64
            )));
        }
        book.in_flight.push(range);
        Ok(())
    }

    /// Whether no batch but `range` (being added, or added already) is
    /// in flight.
    fn alone(&self, range: (u64, u32)) -> bool {
        self.book
            .lock()
            .unwrap()
            .in_flight
            .iter()
            .all(|&r| r == range)
    }

    /// Traces photons `range` (entered) and adds their sums to the partial
    /// unless `cancelled` by then; `traced(ok)` is called in between, once
    /// the photons are traced (ok) or tracing panicked, so the call can be
    /// answered while the sums are added (the next batch then traces
    /// meanwhile, where the pool would idle). The batch leaves `in_flight`
    /// only once added, so a take waits for it. Whether no batch is left
    /// in flight. Blocks.
    fn trace_entered(
        &self,
        range: (u64, u32),
        cancelled: &AtomicBool,
        traced: impl FnOnce(bool),
    ) -> bool {
        // Caught, so that the batch leaves `in_flight` whatever happens
        // and a take never waits for it forever.
        let d = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            sppm::trace_batch(
                &self.scene,
                &self.points,
                &self.settings,
                (self.iteration, range.0, range.1),
            )
        }));
        traced(d.is_ok());
        let add = d.ok().filter(|_| !cancelled.load(Ordering::SeqCst));
        if let Some(d) = &add {
            self.partial.lock().unwrap().add_all(d);
        }
        let mut book = self.book.lock().unwrap();
        book.in_flight.retain(|&r| r != range);
        if add.is_some() {
            book.done.push(range);
        }
        self.settled.notify_all();
        book.in_flight.is_empty()
    }
}

/// `Err` if `current` is a newer iteration of `job`'s render: `job`
/// came late (it stalled on the way, and the render has moved on).
fn refuse_older(current: &Option<Arc<Current>>, job: &IterationJob) -> Result<(), Status> {
    match current {
        Some(c) if job.render != 0 && c.render == job.render && c.iteration > job.iteration => {
            Err(Status::failed_precondition(format!(
                "iteration {} of this render came after its iteration {}: a late request, refused",
                job.iteration, c.iteration
            )))
        }
        _ => Ok(()),
    }
}

#[derive(Clone, Default)]
pub struct SppmState {
    current: Arc<Mutex<Option<Arc<Current>>>>,
    /// Held while a camera pass is traced ahead, so a `BeginIteration`
    /// waits for it rather than tracing the same pass again.
    prepared: Arc<tokio::sync::Mutex<Option<Prepared>>>,
}

impl SppmState {
    /// Traces the next iteration's camera pass ahead, if `current`'s
    /// `BeginIteration` asked for it and it has not started, and keeps it;
    /// the iteration being taken and merged stays current. The slot is
    /// locked before this returns, so a `BeginIteration` that comes first
    /// waits for the pass rather than tracing it again.
    async fn trace_ahead(&self, current: &Current) {
        let Some((scene, job)) = current.ahead.lock().unwrap().take() else {
            return;
        };
        let mut slot = self.prepared.clone().lock_owned().await;
        tokio::spawn(async move {
            let key = job.camera_key();
            match tokio::task::spawn_blocking(move || camera(scene, &job)).await {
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
                None => camera(scene, &job),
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
            // The last iteration's partial, emptied, if nothing holds it.
            let old = {
                let mut current = this.current.lock().unwrap();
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
            let current = Current {
                scene_hash: job.scene_hash,
                render: job.render,
                iteration: job.iteration,
                settings: s,
                scene,
                points: IterationPoints::new(Arc::new(points), &job.radii),
                regions: job.radii.len(),
                book: Mutex::new(Book {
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
            {
                let mut slot = this.current.lock().unwrap();
                refuse_older(&slot, &job)?;
                *slot = Some(current);
            }
            let reply = pb::IterationReply {
                iteration: job.iteration,
                ld: sppm_proto::codec::pack_f32(&ld),
                radii: sppm_proto::codec::pack_f32(&traced_radii),
                visible_points,
                seconds: start.elapsed().as_secs_f64(),
                ahead: was_ahead,
                ..Default::default()
            };
            Ok::<_, Status>((reply, first))
        })
        .await
        .map_err(|e| Status::internal(format!("camera pass failed: {e}")))??;
        let (reply, first) = reply;
        if let Some((current, range)) = first {
            let this = self.clone();
            tokio::spawn(async move { this.trace_first(current, range).await });
        }
        Ok(reply)
    }

    fn current(&self, hash: [u8; 32], iteration: u64) -> Result<Arc<Current>, Status> {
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
            Ok::<_, sppm::partial::Overflow>(encode(apart.take()?, iteration, &[(first, count)]))
        })
        .await
        .map_err(|e| Status::internal(format!("photon pass failed: {e}")))?
        .map_err(|e| Status::out_of_range(e.to_string()))?;
        Ok(pb::PhotonsTraced {
            iteration,
            first,
            count,
            seconds: start.elapsed().as_secs_f64(),
            sums: Some(sums),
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
        let mut guard = Cancelled(Arc::new(AtomicBool::new(false)), true);
        let cancelled = guard.0.clone();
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
        guard.1 = false;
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
        })
    }

    /// The first batch of `current` (entered in `BeginIteration`), traced
    /// while the answer goes back; then, with no batch left, the next
    /// camera pass ahead. A batch that fails is not in the partial's
    /// ranges, so the coordinator has it traced again.
    async fn trace_first(&self, current: Arc<Current>, range: (u64, u32)) {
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
                    Ok(Taken {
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
