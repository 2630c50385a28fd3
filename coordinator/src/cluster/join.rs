//! Workers that join a running render: the coordinator's `Coordinator`
//! service takes a worker's address, connects back with the render's token
//! and hands the connection to the render loop, which gives it the scene
//! and work from the next iteration on.

use super::connect::{Credentials, WorkerConn, connect};
use sppm_proto::pb::{self, coordinator_server::CoordinatorServer};
use std::sync::{Arc, Mutex};
use tonic::{Request, Response, Status};

/// Workers that joined and have not been taken into the render yet.
#[derive(Clone, Default)]
pub struct Joined(Arc<Mutex<Vec<WorkerConn>>>, Arc<tokio::sync::Notify>);

impl Joined {
    /// Takes the workers that joined since the last call.
    pub fn take(&self) -> Vec<WorkerConn> {
        std::mem::take(&mut *self.0.lock().unwrap())
    }

    /// Waits until some worker joins.
    pub async fn wait(&self) {
        loop {
            if !self.0.lock().unwrap().is_empty() {
                return;
            }
            self.1.notified().await;
        }
    }
}

/// Workers joined and not yet taken in, at most: each holds a connection,
/// and a token holder could otherwise join without bound between two
/// iterations.
const MAX_PENDING: usize = 256;

struct Service {
    joined: Joined,
    creds: Credentials,
    secret: Arc<str>,
}

#[tonic::async_trait]
impl pb::coordinator_server::Coordinator for Service {
    async fn join(&self, req: Request<pb::JoinRequest>) -> Result<Response<pb::JoinReply>, Status> {
        let presented = req
            .metadata()
            .get("authorization")
            .and_then(|v| v.to_str().ok())
            .and_then(|v| v.strip_prefix("Bearer "));
        if !presented.is_some_and(|p| sppm_proto::token::same_token(p, &self.secret)) {
            return Err(Status::unauthenticated("joining needs the render's token"));
        }
        let addr = req.into_inner().addr;
        {
            let pending = self.joined.0.lock().unwrap();
            if pending.iter().any(|w| w.addr == addr) {
                return Ok(Response::new(pb::JoinReply {
                    message: "already joining: work starts with the next iteration".into(),
                }));
            }
            if pending.len() >= MAX_PENDING {
                return Err(Status::resource_exhausted(format!(
                    "{MAX_PENDING} workers are waiting to be taken in already; join again later"
                )));
            }
        }
        let conn = connect(&addr, &self.creds)
            .await
            .map_err(|e| Status::unavailable(format!("cannot reach you back: {e}")))?;
        tracing::info!(worker = %addr, "worker joined");
        eprintln!("sppm: worker {addr} joined");
        self.joined.0.lock().unwrap().push(conn);
        self.joined.1.notify_waiters();
        Ok(Response::new(pb::JoinReply {
            message: "joined: work starts with the next iteration".into(),
        }))
    }
}

/// Listens for joining workers on `listener` (for as long as the render
/// runs), over TLS with `identity` when given.
pub fn serve(
    listener: tokio::net::TcpListener,
    secret: &str,
    creds: Credentials,
    identity: Option<tonic::transport::Identity>,
) -> Result<Joined, tonic::transport::Error> {
    let joined = Joined::default();
    let svc = Service {
        joined: joined.clone(),
        creds,
        secret: Arc::from(secret),
    };
    use sppm_proto::serve;
    let mut builder = tonic::transport::Server::builder()
        .max_concurrent_streams(Some(serve::MAX_STREAMS))
        .http2_keepalive_interval(Some(serve::KEEPALIVE))
        .http2_keepalive_timeout(Some(serve::KEEPALIVE_TIMEOUT));
    if let Some(id) = identity {
        builder = builder.tls_config(tonic::transport::ServerTlsConfig::new().identity(id))?;
    }
    tokio::spawn(
        builder
            .add_service(CoordinatorServer::new(svc).max_decoding_message_size(1 << 16))
            .serve_with_incoming(serve::incoming(listener, serve::MAX_CONNECTIONS)),
    );
    Ok(joined)
}
