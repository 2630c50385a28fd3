//! What a running render shows outside itself while it runs: the
//! Prometheus metrics (`--metrics`), read from one shared [`Live`] state
//! that the render loop updates after each merge.
//!
//! - [`metrics`]: the state as Prometheus / OpenMetrics text, and the
//!   HTTP server of `/metrics`.
//! - [`status`]: the live status page (`--status`): the image, the error
//!   map, the workers, the error curve and the ETA, and the same as JSON.
//!
//! The state is a copy of what the render already computes (counts, the
//! cluster's per-worker accounting, the error estimate's median and
//! coverage): nothing here changes the render, and a scrape never waits
//! for it (the lock is held only to copy or replace numbers).

pub mod metrics;
pub mod status;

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
    /// Iterations the statistics held when this run started (a resumed
    /// render's), for the rate of this run's own.
    pub iterations_at_start: u64,
    /// The addresses of the workers in the last iteration.
    pub live_addrs: Vec<String>,
    /// What the render stops at besides its iterations.
    pub target_error: Option<f64>,
    pub time_limit: Option<f64>,
    /// (seconds, median relative bound) at each error estimate.
    pub curve: Vec<(f64, f64)>,
    /// The images published so far, and the last: the preview (sRGB PNG,
    /// as the .png beside the EXR) and the error map (false colour PNG).
    pub snapshot: u64,
    pub image_png: Option<bytes::Bytes>,
    pub error_png: Option<bytes::Bytes>,
}

/// Points of the error curve kept at most: past it, every other one is
/// dropped, so that a long render's curve stays small and spans all of it.
pub const CURVE_POINTS: usize = 1024;

impl State {
    /// Adds a point to the error curve, thinning it past [`CURVE_POINTS`].
    pub fn add_to_curve(&mut self, seconds: f64, median: f64) {
        self.curve.push((seconds, median));
        if self.curve.len() > CURVE_POINTS {
            let kept: Vec<(f64, f64)> = self.curve.iter().copied().step_by(2).collect();
            self.curve = kept;
        }
    }

    /// Seconds until the render stops, estimated at `elapsed`: the soonest
    /// of its iterations at this run's rate so far, its time limit, and the
    /// error target, from the log-log slope of the curve's later half
    /// (`None` when none applies, or the error is not falling).
    pub fn eta(&self, elapsed: f64) -> Option<f64> {
        let mut etas = Vec::new();
        let done = self.iterations.saturating_sub(self.iterations_at_start);
        if let Some(n) = self.iterations_total
            && done > 0
        {
            etas.push(elapsed / done as f64 * n.saturating_sub(self.iterations) as f64);
        }
        if let Some(t) = self.time_limit {
            etas.push((t - elapsed).max(0.0));
        }
        if let (Some(target), Some(&(t_now, e_now))) = (self.target_error, self.curve.last()) {
            let later = &self.curve[self.curve.len() / 2..];
            match crate::fit::log_log_slope(later) {
                _ if e_now <= target => etas.push(0.0),
                // e(t) = e_now (t / t_now)^slope reaches the target at t.
                Some(slope) if slope < 0.0 => {
                    etas.push((t_now * (target / e_now).powf(1.0 / slope) - elapsed).max(0.0))
                }
                _ => {}
            }
        }
        etas.into_iter().reduce(f64::min)
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    /// Each way a render stops gives its ETA; the soonest wins.
    #[test]
    fn the_eta_is_the_soonest_stop() {
        let mut s = State {
            iterations: 30,
            iterations_at_start: 10,
            iterations_total: Some(110),
            ..Default::default()
        };
        // 20 iterations in 10 s: 80 more take 40 s.
        assert_eq!(s.eta(10.0), Some(40.0));
        s.time_limit = Some(25.0);
        assert_eq!(s.eta(10.0), Some(15.0));
        // An error falling as t^-1/2 from 0.04 at 10 s reaches 0.02 at 40 s.
        let mut e = State {
            target_error: Some(0.02),
            ..Default::default()
        };
        for t in 1..=10 {
            e.add_to_curve(t as f64, 0.04 * (10.0 / t as f64).sqrt());
        }
        assert!(
            (e.eta(10.0).unwrap() - 30.0).abs() < 1e-6,
            "{:?}",
            e.eta(10.0)
        );
        e.add_to_curve(11.0, 0.5);
        e.add_to_curve(12.0, 0.6);
        e.add_to_curve(13.0, 0.7);
        e.add_to_curve(14.0, 0.8);
        e.add_to_curve(15.0, 0.9);
        e.add_to_curve(16.0, 1.0);
        assert_eq!(e.eta(16.0), None, "a rising error gives no estimate");
    }

    #[test]
    fn the_curve_is_thinned_past_its_size() {
        let mut s = State::default();
        for i in 0..(3 * CURVE_POINTS) {
            s.add_to_curve(i as f64, 1.0);
        }
        assert!(s.curve.len() <= CURVE_POINTS && s.curve.len() > CURVE_POINTS / 2);
        assert_eq!(s.curve[0].0, 0.0);
    }
}
