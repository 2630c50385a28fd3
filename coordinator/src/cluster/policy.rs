//! What every call to a worker is judged by: the fault it can end in, the
//! deadline it gets, the share of a broadcast it answers, and what is
//! counted per worker.

use super::causes::status_text;
use super::connect::ConnectError;
use std::time::Duration;

/// Why one call failed.
#[derive(Clone, Debug)]
pub struct Fault {
    pub code: tonic::Code,
    pub message: String,
}

impl Fault {
    /// Whether the request itself cannot be served, so that no other
    /// worker would answer it either: refused as invalid, or a photon sum
    /// that overflowed its fixed point (the same photons overflow anywhere).
    pub fn refuses_the_request(&self) -> bool {
        matches!(
            self.code,
            tonic::Code::InvalidArgument | tonic::Code::OutOfRange
        )
    }

    /// An answer that arrived but is not what was asked for.
    pub fn data_loss(message: impl Into<String>) -> Fault {
        Fault {
            code: tonic::Code::DataLoss,
            message: message.into(),
        }
    }
}

/// A malformed answer: a data-loss fault naming the array.
impl From<sppm_proto::codec::CodecError> for Fault {
    fn from(e: sppm_proto::codec::CodecError) -> Self {
        Fault::data_loss(e.to_string())
    }
}

impl From<tonic::Status> for Fault {
    fn from(s: tonic::Status) -> Self {
        Fault {
            code: s.code(),
            message: status_text(&s),
        }
    }
}

/// A call's result and what it cost: (output, samples or photons, the
/// worker's own seconds).
pub type Done<O> = (O, u64, f64);

/// Why the cluster could not do what it was asked.
#[derive(Debug, thiserror::Error)]
pub enum ClusterError {
    #[error("every worker failed; the last said: {0}")]
    NoWorkers(String),
    #[error("the workers refused the request: {0}")]
    Refused(String),
    #[error(transparent)]
    Connect(#[from] ConnectError),
}

/// Per-worker accounting for the summary.
#[derive(Clone, Debug, Default)]
pub struct WorkerStats {
    pub addr: String,
    pub jobs: u64,
    pub samples: u64,
    pub seconds: f64,
    /// Calls that failed (the worker was retired).
    pub failures: u64,
    /// Deadlines missed (the job went to another worker).
    pub late: u64,
    /// Results that came after another copy had won, dropped.
    pub dropped: u64,
    /// Backup copies of other workers' stragglers taken.
    pub backups: u64,
}

impl WorkerStats {
    pub fn new(addr: &str) -> WorkerStats {
        WorkerStats {
            addr: addr.to_string(),
            ..Default::default()
        }
    }

    pub fn add(&mut self, o: &WorkerStats) {
        self.jobs += o.jobs;
        self.samples += o.samples;
        self.seconds += o.seconds;
        self.failures += o.failures;
        self.late += o.late;
        self.dropped += o.dropped;
        self.backups += o.backups;
    }
}

/// The deadline policy of every call: a fixed one, or adaptive (10 x the
/// slowest call of the same kind so far, at least `floor`, and `initial`
/// before any has ended).
#[derive(Clone, Copy, Debug)]
pub struct Deadline {
    pub fixed: Option<Duration>,
    pub initial: Duration,
    pub floor: Duration,
}

impl Default for Deadline {
    fn default() -> Self {
        Deadline {
            fixed: None,
            initial: Duration::from_secs(300),
            // Above a busy machine's hiccups; a stall costs at most this.
            floor: Duration::from_secs(5),
        }
    }
}

impl Deadline {
    /// The limit for a call whose kind's slowest so far took `slowest`.
    pub fn limit(&self, slowest: Option<Duration>) -> Duration {
        self.fixed
            .unwrap_or_else(|| slowest.map_or(self.initial, |s| (s * 10).max(self.floor)))
    }
}

/// Which worker of how many a broadcast call goes to, for requests that
/// divide something among the workers (rows of direct light).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Share {
    pub index: u32,
    pub count: u32,
}

impl Share {
    /// Rows [first, end) of `rows` that this share takes.
    pub fn rows(&self, rows: u32) -> (u32, u32) {
        let at = |i: u32| (i as u64 * rows as u64 / self.count as u64) as u32;
        (at(self.index), at(self.index + 1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn invalid_requests_and_overflows_refuse_the_request_other_faults_do_not() {
        let f = |code| Fault {
            code,
            message: String::new(),
        };
        assert!(f(tonic::Code::InvalidArgument).refuses_the_request());
        assert!(f(tonic::Code::OutOfRange).refuses_the_request());
        for code in [
            tonic::Code::DataLoss,
            tonic::Code::Internal,
            tonic::Code::Unavailable,
            tonic::Code::DeadlineExceeded,
            tonic::Code::FailedPrecondition,
        ] {
            assert!(!f(code).refuses_the_request(), "{code:?}");
        }
    }

    #[test]
    fn a_status_names_its_causes_each_once() {
        #[derive(Debug)]
        struct E(&'static str, Option<Box<E>>);
        impl std::fmt::Display for E {
            fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(self.0)
            }
        }
        impl std::error::Error for E {
            fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
                self.1.as_deref().map(|e| e as _)
            }
        }
        let reset = E(
            "transport error",
            Some(Box::new(E("connection reset", None))),
        );
        let mut s = tonic::Status::unavailable("transport error");
        s.set_source(std::sync::Arc::new(reset));
        assert_eq!(status_text(&s), "transport error: connection reset");
        assert_eq!(status_text(&tonic::Status::internal("x")), "x");
        // A message that is the last cause's text is not said first.
        let refused = E(
            "transport error",
            Some(Box::new(E("Connection refused", None))),
        );
        let mut s = tonic::Status::unavailable("Connection refused");
        s.set_source(std::sync::Arc::new(refused));
        assert_eq!(status_text(&s), "transport error: Connection refused");
    }

    #[test]
    fn shares_cover_the_rows_once() {
        for count in 1..7 {
            let mut next = 0;
            for index in 0..count {
                let (a, b) = Share { index, count }.rows(37);
                assert_eq!(a, next);
                next = b;
            }
            assert_eq!(next, 37);
        }
    }

    #[test]
    fn the_adaptive_deadline_is_ten_times_the_slowest_above_the_floor() {
        let d = Deadline::default();
        assert_eq!(d.limit(None), d.initial);
        assert_eq!(d.limit(Some(Duration::from_millis(10))), d.floor);
        assert_eq!(
            d.limit(Some(Duration::from_secs(1))),
            Duration::from_secs(10)
        );
        let fixed = Deadline {
            fixed: Some(Duration::from_secs(3)),
            ..d
        };
        assert_eq!(
            fixed.limit(Some(Duration::from_secs(100))),
            Duration::from_secs(3)
        );
    }
}
