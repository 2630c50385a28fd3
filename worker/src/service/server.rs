//! Starting the worker's server: the token check every call passes, the
//! message bounds, compression, TLS and health every worker has, and the
//! service (or the replay workers) behind them. The calls themselves are
//! `service`'s.

use super::{Inject, WorkerService, replay};
use sppm_proto::MAX_MESSAGE_BYTES;
use sppm_proto::pb::{self, worker_server::WorkerServer};
use std::future::Future;
use std::sync::{Arc, Mutex};
use tonic::{Request, Status};

/// Refuses calls that do not present the render's token (when there is one).
#[derive(Clone)]
struct CheckToken(Option<Arc<str>>);

impl tonic::service::Interceptor for CheckToken {
    fn call(&mut self, req: Request<()>) -> Result<Request<()>, Status> {
        let Some(token) = &self.0 else { return Ok(req) };
        let presented = req
            .metadata()
            .get("authorization")
            .and_then(|v| v.to_str().ok());
        match presented.and_then(|p| p.strip_prefix("Bearer ")) {
            // In a time that tells neither the token nor its length.
            Some(p) if sppm_proto::token::same_token(p, token) => Ok(req),
            Some(_) => Err(Status::unauthenticated("wrong render token")),
            None => Err(Status::unauthenticated(
                "this worker needs the render's token",
            )),
        }
    }
}

/// How the server runs.
#[derive(Default)]
pub struct ServeOptions {
    /// Serve only callers that present this token.
    pub token: Option<String>,
    /// Serve over TLS with this certificate and key.
    pub identity: Option<tonic::transport::Identity>,
    /// Fault injection for tests of the coordinator's checks: every photon
    /// batch answers with a region index outside the image.
    pub corrupt_deltas: bool,
    /// Fault injection for tests: exit when relaying, once the children's
    /// partials are taken.
    pub exit_after_relaying: bool,
    /// Fault injection for tests: stall the first partial taken from this
    /// worker.
    pub stall_first_partial: Option<std::time::Duration>,
    /// Fault injection for tests: stall the first `BeginIteration` this
    /// worker gets.
    pub stall_first_begin: Option<std::time::Duration>,
    /// Fault injection for tests: faults the coordinator should survive.
    pub inject: Inject,
}

/// Serves the `Worker` service on `listener` until `shutdown` completes.
pub async fn run(
    listener: tokio::net::TcpListener,
    options: ServeOptions,
    shutdown: impl Future<Output = ()>,
) -> Result<(), tonic::transport::Error> {
    let ServeOptions {
        token,
        identity,
        corrupt_deltas,
        exit_after_relaying,
        stall_first_partial,
        stall_first_begin,
        inject,
    } = options;
    let svc = WorkerService {
        corrupt_deltas,
        exit_after_relaying,
        stall_first_partial: Arc::new(Mutex::new(stall_first_partial)),
        stall_first_begin: Arc::new(Mutex::new(stall_first_begin)),
        inject,
        calls_to_fail: Arc::new(inject.fail_first_calls.into()),
        crash_calls: Arc::default(),
        token: token.as_deref().map(Arc::from),
        ..Default::default()
    };
    serve(svc, listener, token, identity, shutdown).await
}

/// Serves `photons`' replay workers (`replay`), one on each of `listeners`,
/// until `shutdown` completes.
pub async fn run_replay(
    listeners: Vec<tokio::net::TcpListener>,
    token: Option<String>,
    photons: u32,
    shutdown: impl Future<Output = ()>,
) -> Result<(), tonic::transport::Error> {
    let shared = replay::Shared::new(photons, token.clone());
    let mut servers = tokio::task::JoinSet::new();
    for l in listeners {
        let svc = replay::ReplayService::new(shared.clone());
        servers.spawn(serve(svc, l, token.clone(), None, std::future::pending()));
    }
    tokio::select! {
        _ = shutdown => Ok(()),
        Some(r) = servers.join_next() => r.expect("a replay server panicked"),
    }
}

/// Serves `svc` with the token check, the message bounds and compression
/// every worker has.
async fn serve<S: pb::worker_server::Worker>(
    svc: S,
    listener: tokio::net::TcpListener,
    token: Option<String>,
    identity: Option<tonic::transport::Identity>,
    shutdown: impl Future<Output = ()>,
) -> Result<(), tonic::transport::Error> {
    let svc = WorkerServer::new(svc)
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
        .accept_compressed(tonic::codec::CompressionEncoding::Zstd)
        .send_compressed(tonic::codec::CompressionEncoding::Zstd);
    let svc =
        tonic::service::interceptor::InterceptedService::new(svc, CheckToken(token.map(Arc::from)));
    use sppm_proto::serve;
    let incoming = serve::incoming(listener, serve::MAX_CONNECTIONS);
    let mut builder = serve::server(identity)?;
    // SERVING from the first call this server can answer, which is when it
    // can take a scene; NOT_SERVING once it is told to stop (a pod being
    // deleted gets SIGTERM, and its calls in flight finish).
    let (health, health_svc) = serve::health(pb::worker_server::SERVICE_NAME).await;
    health.set(true).await;
    let shutdown = async move {
        shutdown.await;
        health.stopping().await;
    };
    builder
        .add_service(health_svc)
        .add_service(svc)
        .serve_with_incoming_shutdown(incoming, shutdown)
        .await
}
