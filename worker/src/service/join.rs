//! Joining a listening coordinator (`sppm-worker --join`): offering this
//! worker's address, waiting for a coordinator that is not up yet, and,
//! with `--exit-when-done`, following the render's health to its end.

use sppm_proto::pb;
use std::time::{Duration, Instant};
use tonic::Request;

/// Why joining a coordinator failed; each names the coordinator.
#[derive(Debug, thiserror::Error)]
pub enum JoinError {
    #[error("{0}: not an address: {1}")]
    Address(String, String),
    #[error("{0}: {1}")]
    Plain(String, String),
    #[error("TLS: {0}")]
    Tls(String),
    #[error("cannot reach the coordinator at {0}: {1}")]
    Unreachable(String, String),
    #[error("the token must be printable ASCII")]
    Token,
    #[error("the coordinator at {0} refused: {1}")]
    Refused(String, String),
    #[error("the render at {0} has finished: {1}")]
    Finished(String, String),
}

/// The channel to the coordinator at `coordinator` (host:port, or a URL),
/// over TLS when `tls` is given; kept alive by pings, so that a coordinator
/// that vanished is noticed.
async fn channel(
    coordinator: &str,
    tls: Option<&tonic::transport::ClientTlsConfig>,
) -> Result<tonic::transport::Channel, JoinError> {
    sppm_proto::token::check_scheme(coordinator, tls.is_some())
        .map_err(|why| JoinError::Plain(coordinator.into(), why.to_string()))?;
    let scheme = if tls.is_some() { "https" } else { "http" };
    let uri = if coordinator.contains("://") {
        coordinator.to_string()
    } else {
        format!("{scheme}://{coordinator}")
    };
    let mut endpoint = tonic::transport::Endpoint::from_shared(uri)
        .map_err(|e| JoinError::Address(coordinator.into(), e.to_string()))?
        .connect_timeout(Duration::from_secs(10))
        .http2_keep_alive_interval(sppm_proto::serve::KEEPALIVE)
        .keep_alive_timeout(sppm_proto::serve::KEEPALIVE_TIMEOUT)
        .keep_alive_while_idle(true);
    if let Some(tls) = tls {
        endpoint = endpoint
            .tls_config(tls.clone())
            .map_err(|e| JoinError::Tls(e.to_string()))?;
    }
    endpoint
        .connect()
        .await
        .map_err(|e| JoinError::Unreachable(coordinator.into(), e.to_string()))
}

/// Offers this worker, reachable at `advertise`, to the coordinator at
/// `coordinator` (host:port), presenting the render's token; returns the
/// coordinator's answer.
pub async fn join(
    coordinator: &str,
    advertise: &str,
    token: Option<&str>,
    tls: Option<tonic::transport::ClientTlsConfig>,
) -> Result<String, JoinError> {
    let channel = channel(coordinator, tls.as_ref()).await?;
    let mut client = pb::coordinator_client::CoordinatorClient::new(channel);
    let mut req = Request::new(pb::JoinRequest {
        addr: advertise.to_string(),
    });
    if let Some(t) = token {
        let v = format!("Bearer {t}")
            .parse()
            .map_err(|_| JoinError::Token)?;
        req.metadata_mut().insert("authorization", v);
    }
    // The coordinator calls this worker back (connect, Hello) before it
    // answers: within 10 + 10 s, or it is stuck.
    let wait = Duration::from_secs(30);
    tokio::time::timeout(wait, client.join(req))
        .await
        .map_err(|_| {
            JoinError::Unreachable(coordinator.into(), "no answer to Join within 30 s".into())
        })?
        .map(|r| r.into_inner().message)
        .map_err(|s| match s.code() {
            tonic::Code::FailedPrecondition => {
                JoinError::Finished(coordinator.into(), s.message().to_string())
            }
            _ => JoinError::Refused(coordinator.into(), s.message().to_string()),
        })
}

/// How `--join` goes about it.
#[derive(Clone, Debug)]
pub struct JoinOptions {
    pub coordinator: String,
    pub advertise: String,
    pub token: Option<String>,
    pub tls: Option<tonic::transport::ClientTlsConfig>,
    /// How long a coordinator that cannot be reached is tried again: one
    /// that is not up yet (a cluster starts the coordinator and its
    /// workers at once), or one that is restarting.
    pub wait: Duration,
    /// Follow the render's health after joining, and return when it is
    /// over (`--exit-when-done`: workers that are a batch job of their own).
    pub follow: bool,
}

/// Joins as `o` says; without `o.follow`, returns the coordinator's answer.
/// With it, watches the coordinator's health (`sppm.v1.Coordinator`) and
/// returns once the render is over: the coordinator says NOT_SERVING,
/// refuses the join as finished, or is gone and cannot be reached again
/// within `o.wait`. A coordinator that comes back within it (restarted,
/// resuming its checkpoint) is joined again.
pub async fn join_and_follow(o: &JoinOptions) -> Result<String, JoinError> {
    let mut joined_once = false;
    loop {
        let answer = match join_waiting(o).await {
            Ok(a) => a,
            Err(JoinError::Finished(c, m)) if o.follow => {
                return Ok(format!("the render at {c} has finished ({m})"));
            }
            Err(JoinError::Unreachable(c, _)) if o.follow && joined_once => {
                return Ok(format!(
                    "the coordinator at {c} is gone and did not come back within {} s",
                    o.wait.as_secs()
                ));
            }
            Err(e) => return Err(e),
        };
        if !o.follow {
            return Ok(answer);
        }
        eprintln!("sppm-worker: {answer}");
        joined_once = true;
        if watch(o).await? {
            return Ok(format!("the render at {} has finished", o.coordinator));
        }
        eprintln!(
            "sppm-worker: lost the coordinator at {}; joining again",
            o.coordinator
        );
    }
}

/// [`join`], tried again while the coordinator cannot be reached, for up
/// to `o.wait`.
async fn join_waiting(o: &JoinOptions) -> Result<String, JoinError> {
    let start = Instant::now();
    let mut pause = Duration::from_millis(250);
    loop {
        let tried = join(
            &o.coordinator,
            &o.advertise,
            o.token.as_deref(),
            o.tls.clone(),
        )
        .await;
        match tried {
            Err(JoinError::Unreachable(..)) if start.elapsed() + pause < o.wait => {
                tokio::time::sleep(pause).await;
                pause = (pause * 2).min(Duration::from_secs(5));
            }
            other => return other,
        }
    }
}

/// Watches the coordinator's health: true once it says NOT_SERVING (the
/// render is over), false when the watch breaks (the coordinator is gone).
async fn watch(o: &JoinOptions) -> Result<bool, JoinError> {
    use tonic_health::pb::health_check_response::ServingStatus;
    let Ok(channel) = channel(&o.coordinator, o.tls.as_ref()).await else {
        return Ok(false);
    };
    let mut health = tonic_health::pb::health_client::HealthClient::new(channel);
    let req = tonic_health::pb::HealthCheckRequest {
        service: pb::coordinator_server::SERVICE_NAME.into(),
    };
    let Ok(stream) = health.watch(req).await else {
        return Ok(false);
    };
    let mut stream = stream.into_inner();
    while let Ok(Some(m)) = stream.message().await {
        if m.status() == ServingStatus::NotServing {
            return Ok(true);
        }
    }
    Ok(false)
}
