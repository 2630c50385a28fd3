//! The state of the iteration a worker is in (docs/design.md, step 3): the
//! visible points and their grid, which photon ranges are being traced and
//! which are in the partial, the partial itself, and the last take.

use super::IterationJob;
use crate::integrators::sppm::{self, IterationPoints, IterationSettings, Partial};
use crate::scene::Scene;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use tonic::Status;

/// Which photon ranges of the current iteration are being traced (or
/// added) here and which are in the partial.
pub(super) struct PhotonRanges {
    pub(super) in_flight: Vec<(u64, u32)>,
    pub(super) done: Vec<(u64, u32)>,
    /// The last take, from which every stripe of its round is served.
    pub(super) taken: Option<(u32, TakenPartial)>,
}

/// A partial taken: the photon ranges it covers, their sums.
#[derive(Clone)]
pub(super) struct TakenPartial {
    pub(super) ranges: Arc<Vec<(u64, u32)>>,
    pub(super) sums: Arc<sppm::RegionSums>,
}

pub(super) fn overlaps(a: (u64, u32), b: (u64, u32)) -> bool {
    a.0 < b.0 + b.1 as u64 && b.0 < a.0 + a.1 as u64
}

pub(super) struct IterationState {
    pub(super) scene_hash: [u8; 32],
    /// `IterationRequest.render` (0: not said).
    pub(super) render: u64,
    pub(super) iteration: u64,
    pub(super) settings: IterationSettings,
    pub(super) scene: Arc<Scene>,
    pub(super) points: IterationPoints,
    /// Regions (pixels) of the image.
    pub(super) regions: usize,
    pub(super) book: Mutex<PhotonRanges>,
    /// The partial, apart from the book: a batch is added to it (some
    /// 20 ms at 512 x 512) while the next batch is entered.
    pub(super) partial: Mutex<Partial>,
    /// Signalled when a batch leaves `book.in_flight`.
    pub(super) settled: Condvar,
    /// The next iteration's camera pass, to trace ahead at the first take:
    /// the scene as loaded (not at this iteration's time) and its job.
    pub(super) ahead: Mutex<Option<(Arc<Scene>, IterationJob)>>,
}

impl IterationState {
    /// Photons `range` marked as being traced here, unless they overlap
    /// photons of the iteration traced or being traced here already.
    pub(super) fn enter(&self, range: (u64, u32)) -> Result<(), Status> {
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
    pub(super) fn alone(&self, range: (u64, u32)) -> bool {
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
    pub(super) fn trace_entered(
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
        if let Ok(d) = &d {
            let n = d.counts;
            tracing::debug!(
                iteration = self.iteration,
                first = range.0,
                uniform = n.uniform,
                visible = n.visible,
                mutated = n.mutated,
                accepted = n.accepted,
                "photons: {:.2}% of the uniform photons visible, {:.1}% of the chains' mutations accepted",
                100.0 * n.visible as f64 / n.uniform.max(1) as f64,
                100.0 * n.accepted as f64 / n.mutated.max(1) as f64,
            );
        }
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
pub(super) fn refuse_older(
    current: &Option<Arc<IterationState>>,
    job: &IterationJob,
) -> Result<(), Status> {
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
