//! What a running render shows outside itself while it runs: the
//! Prometheus metrics (`--metrics`), read from one shared [`Live`] state
//! that the render loop updates after each merge.
//!
//! - [`metrics`]: the state as Prometheus / OpenMetrics text, and the
//!   HTTP server of `/metrics`.
//!
//! The state is a copy of what the render already computes (counts, the
//! cluster's per-worker accounting, the error estimate's median and
//! coverage): nothing here changes the render, and a scrape never waits
//! for it (the lock is held only to copy or replace numbers).

pub mod metrics;

use crate::cluster::WorkerStats;
use std::sync::{Arc, Mutex};
use std::time::Instant;

/// The shared state, cheap to clone.
#[derive(Clone)]
pub struct Live(Arc<Shared>);

struct Shared {
    started: Instant,
    state: Mutex<State>,
}

/// One copy of the state.
#[derive(Clone, Debug, Default)]
pub struct State {
    /// `sppm`, `ppm`, `pt` or `pm`.
    pub integrator: String,
    pub width: u32,
    pub height: u32,
    /// Iterations in the statistics (a resumed render counts those it
    /// resumed from) and the iterations asked for (`None`: until a time
    /// limit or the error target).
    pub iterations: u64,
    pub iterations_total: Option<u64>,
    /// Photons (sppm, ppm) or camera samples (pt, pm) this run merged into
    /// the image.
    pub merged: u64,
    /// Photons traced in the jobs the coordinator took
    /// (`IterationCost::traced`).
    pub traced: u64,
    /// What the workers traced and the coordinator took, per worker, with
    /// their jobs, failures, late calls, dropped copies and backups.
    pub workers: Vec<WorkerStats>,
    /// Workers taking part in the last iteration.
    pub live_workers: usize,
    /// Seconds of the coordinator's merges, summed.
    pub merge_seconds: f64,
    /// Bytes on the worker sockets: to and from the workers.
    pub bytes_sent: u64,
    pub bytes_received: u64,
    /// The error estimate's median relative bound, and the share of pixels
    /// under the target (when there is one), at the last estimate.
    pub error_median: Option<f64>,
    pub error_coverage: Option<f64>,
    /// The last checkpoint written, if any.
    pub checkpoint_at: Option<Instant>,
    /// The render is over (its image is being written or is written).
    pub finished: bool,
}

impl Live {
    pub fn new(integrator: &str, width: u32, height: u32) -> Live {
        Live(Arc::new(Shared {
            started: Instant::now(),
            state: Mutex::new(State {
                integrator: integrator.to_string(),
                width,
                height,
                ..Default::default()
            }),
        }))
    }

    /// Seconds since the render started.
    pub fn elapsed(&self) -> f64 {
        self.0.started.elapsed().as_secs_f64()
    }

    /// A copy of the state.
    pub fn get(&self) -> State {
        self.0.state.lock().unwrap().clone()
    }

    /// Changes the state under the lock.
    pub fn update(&self, f: impl FnOnce(&mut State)) {
        f(&mut self.0.state.lock().unwrap());
    }
}
