//! `--metrics ADDR`: the render's state as Prometheus metrics, in the
//! OpenMetrics text format (which Prometheus scrapes), at `/metrics`.
//!
//! Every value is read from [`Live`] at the scrape, by a collector: the
//! counters are the render's own running totals (a resumed render's
//! iterations start where its checkpoint was), never a second count kept
//! beside them.

use super::{Live, State};
use prometheus_client::collector::Collector;
use prometheus_client::encoding::{DescriptorEncoder, EncodeMetric};
use prometheus_client::metrics::counter::ConstCounter;
use prometheus_client::metrics::gauge::ConstGauge;
use prometheus_client::registry::{Registry, Unit};

/// The OpenMetrics text of `state`, `elapsed` seconds into the render.
pub fn encode(state: &State, elapsed: f64) -> String {
    let mut registry = Registry::with_prefix("sppm");
    registry.register_collector(Box::new(Snapshot {
        state: state.clone(),
        elapsed,
    }));
    let mut text = String::new();
    prometheus_client::encoding::text::encode(&mut text, &registry)
        .expect("writing to a String does not fail");
    text
}

/// What one scrape encodes.
#[derive(Debug)]
struct Snapshot {
    state: State,
    elapsed: f64,
}

/// One metric without labels.
fn one(
    e: &mut DescriptorEncoder,
    name: &str,
    help: &str,
    unit: Option<&Unit>,
    m: impl EncodeMetric,
) -> Result<(), std::fmt::Error> {
    let enc = e.encode_descriptor(name, help, unit, m.metric_type())?;
    m.encode(enc)
}

/// One counter a worker, labelled `worker="ADDR"`.
fn per_worker(
    e: &mut DescriptorEncoder,
    s: &State,
    name: &str,
    help: &str,
    value: impl Fn(&crate::cluster::WorkerStats) -> u64,
) -> Result<(), std::fmt::Error> {
    let mut enc = e.encode_descriptor(
        name,
        help,
        None,
        prometheus_client::metrics::MetricType::Counter,
    )?;
    for w in &s.workers {
        let labels = [("worker", w.addr.as_str())];
        ConstCounter::new(value(w)).encode(enc.encode_family(&labels)?)?;
    }
    Ok(())
}

impl Collector for Snapshot {
    fn encode(&self, mut e: DescriptorEncoder) -> Result<(), std::fmt::Error> {
        let s = &self.state;
        let e = &mut e;
        one(
            e,
            "iterations",
            "Iterations merged into the statistics",
            None,
            ConstCounter::new(s.iterations),
        )?;
        if let Some(n) = s.iterations_total {
            one(
                e,
                "iterations_target",
                "Iterations asked for",
                None,
                ConstGauge::new(n as i64),
            )?;
        }
        one(
            e,
            "photons_traced",
            "Photons traced in the jobs the coordinator took, one copy each; more than merged when an iteration lost its workers and began again",
            None,
            ConstCounter::new(s.traced),
        )?;
        one(
            e,
            "photons_merged",
            "Photons this run merged into the image",
            None,
            ConstCounter::new(s.merged),
        )?;
        let rate = s.merged as f64 / self.elapsed.max(1e-9);
        one(
            e,
            "photons_per_second",
            "Photons merged per second of the render so far",
            None,
            ConstGauge::new(rate),
        )?;
        one(
            e,
            "elapsed",
            "Seconds since the render started",
            Some(&Unit::Seconds),
            ConstGauge::new(self.elapsed),
        )?;
        one(
            e,
            "workers",
            "Workers in the last iteration",
            None,
            ConstGauge::new(s.live_workers as i64),
        )?;
        per_worker(
            e,
            s,
            "worker_jobs",
            "Queued photon jobs a worker finished (not its first job of each iteration, sent with the camera pass)",
            |w| w.jobs,
        )?;
        per_worker(
            e,
            s,
            "worker_queued_photons",
            "Photons of the queued jobs a worker finished (not its first job of each iteration, sent with the camera pass)",
            |w| w.samples,
        )?;
        per_worker(
            e,
            s,
            "worker_failures",
            "Calls of a worker that failed",
            |w| w.failures,
        )?;
        per_worker(e, s, "worker_late", "Deadlines a worker missed", |w| w.late)?;
        per_worker(
            e,
            s,
            "worker_dropped",
            "Answers of a worker dropped (another copy won)",
            |w| w.dropped,
        )?;
        per_worker(
            e,
            s,
            "worker_backups",
            "Backup copies of stragglers a worker took",
            |w| w.backups,
        )?;
        one(
            e,
            "merge",
            "Seconds the coordinator spent merging partials",
            Some(&Unit::Seconds),
            ConstCounter::new(s.merge_seconds),
        )?;
        one(
            e,
            "sent",
            "Bytes sent to the workers",
            Some(&Unit::Bytes),
            ConstCounter::new(s.bytes_sent),
        )?;
        one(
            e,
            "received",
            "Bytes received from the workers",
            Some(&Unit::Bytes),
            ConstCounter::new(s.bytes_received),
        )?;
        if let Some(m) = s.error_median {
            one(
                e,
                "error_median",
                "Median relative error bound over the pixels",
                None,
                ConstGauge::new(m),
            )?;
        }
        if let Some(c) = s.error_coverage {
            one(
                e,
                "error_coverage",
                "Share of pixels whose bound is under the target error",
                None,
                ConstGauge::new(c),
            )?;
        }
        if let Some(at) = s.checkpoint_at {
            let age = at.elapsed().as_secs_f64();
            one(
                e,
                "checkpoint_age",
                "Seconds since the last checkpoint was written",
                Some(&Unit::Seconds),
                ConstGauge::new(age),
            )?;
        }
        one(
            e,
            "finished",
            "1 once the render's iterations are done",
            None,
            ConstGauge::new(s.finished as i64),
        )?;
        Ok(())
    }
}

/// Serves `/metrics` for `live` on `listener`, until the process ends.
pub fn serve(listener: tokio::net::TcpListener, live: Live) {
    use axum::http::header::CONTENT_TYPE;
    let app = axum::Router::new().route(
        "/metrics",
        axum::routing::get(move || {
            let live = live.clone();
            async move {
                let text = encode(&live.get(), live.elapsed());
                (
                    [(
                        CONTENT_TYPE,
                        "application/openmetrics-text; version=1.0.0; charset=utf-8",
                    )],
                    text,
                )
            }
        }),
    );
    tokio::spawn(async move {
        if let Err(e) = axum::serve(listener, app).await {
            tracing::warn!(error = %e, "the metrics server stopped");
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::cluster::WorkerStats;

    /// The text is OpenMetrics: each family typed, counters as `_total`,
    /// units as suffixes, one line a worker, `# EOF` last.
    #[test]
    fn the_state_encodes_as_openmetrics() {
        let mut s = State {
            iterations: 7,
            merged: 1000,
            bytes_sent: 5,
            error_median: Some(0.02),
            ..Default::default()
        };
        s.workers = vec![
            WorkerStats::new("10.0.0.1:7000"),
            WorkerStats::new("10.0.0.2:7000"),
        ];
        s.workers[1].jobs = 3;
        let t = encode(&s, 2.0);
        for line in [
            "# TYPE sppm_iterations counter",
            "sppm_iterations_total 7",
            "sppm_photons_merged_total 1000",
            "sppm_photons_per_second 500.0",
            "sppm_sent_bytes_total 5",
            "sppm_error_median 0.02",
            "sppm_worker_jobs_total{worker=\"10.0.0.2:7000\"} 3",
            "sppm_worker_jobs_total{worker=\"10.0.0.1:7000\"} 0",
        ] {
            assert!(t.lines().any(|l| l == line), "no line {line:?} in\n{t}");
        }
        assert!(!t.contains("error_coverage"), "no target, no coverage");
        assert_eq!(t.lines().last(), Some("# EOF"));
    }
}
