//! Workers whose call failed: which faults may pass, and how long such a
//! worker rests before it is tried again.
//!
//! A fault of the network or of the worker's process (a reset connection,
//! a restarted worker, a call cancelled under it) may be gone a moment
//! later: the worker rests, [`backoff`] long, and is then given the scene
//! again like a worker that joins ([`super::Cluster::refresh`]). A fault
//! that says the worker is wrong (a garbage answer, a refusal of what
//! every other worker took, a token it does not accept) is not retried.
//! Either way its job went to another worker at once, so a retry costs the
//! render nothing but the probe.

use super::WorkerConn;
use super::policy::Fault;
use std::time::Duration;
use tokio::time::Instant;

/// Failures in a row (without a job done in between) after which a worker
/// is retired for the render: it rests 1, 2, 4 and 8 s before the tries
/// after its first four.
pub const STRIKES: u32 = 4;
/// The first rest; each failure in a row doubles it.
pub const FIRST_REST: Duration = Duration::from_secs(1);

/// A worker resting after a failed call.
pub struct Resting {
    pub conn: WorkerConn,
    pub until: Instant,
}

/// How long a worker rests after its `strike`-th failure in a row (from
/// 1), or `None` once it has failed [`STRIKES`] times: retired.
pub fn backoff(strike: u32) -> Option<Duration> {
    (1..=STRIKES)
        .contains(&strike)
        .then(|| FIRST_REST * (1 << (strike - 1)))
}

impl Fault {
    /// Whether the fault may pass, so that the worker is worth trying
    /// again: the transport's and the process's faults, not the answers
    /// that show the worker wrong.
    pub fn may_pass(&self) -> bool {
        use tonic::Code::*;
        match self.code {
            // The connection, the process or its load (a worker restarted
            // without the scene answers FailedPrecondition; the retry
            // gives it the scene again).
            Unavailable | Unknown | Cancelled | Aborted | ResourceExhausted | Internal
            | DeadlineExceeded | FailedPrecondition => true,
            // A garbage answer, a request refused that others take, a
            // token or a protocol the worker does not share.
            DataLoss | InvalidArgument | OutOfRange | Unauthenticated | PermissionDenied
            | Unimplemented | NotFound | AlreadyExists | Ok => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rests_double_until_the_worker_is_retired() {
        let s = Duration::from_secs;
        let rests: Vec<_> = (1..=5).map(backoff).collect();
        assert_eq!(
            rests,
            [Some(s(1)), Some(s(2)), Some(s(4)), Some(s(8)), None]
        );
        assert_eq!(backoff(0), None);
    }

    #[test]
    fn transport_faults_may_pass_wrong_answers_do_not() {
        let f = |code| Fault {
            code,
            message: String::new(),
        };
        for code in [
            tonic::Code::Unavailable,
            tonic::Code::Unknown,
            tonic::Code::Internal,
            tonic::Code::FailedPrecondition,
        ] {
            assert!(f(code).may_pass(), "{code:?}");
        }
        for code in [
            tonic::Code::DataLoss,
            tonic::Code::InvalidArgument,
            tonic::Code::Unauthenticated,
            tonic::Code::Unimplemented,
        ] {
            assert!(!f(code).may_pass(), "{code:?}");
        }
    }
}
