//! Workers that join a running render: the coordinator's `Coordinator`
//! service takes a worker's address, connects back with the render's token
//! and hands the connection to the render loop, which gives it the scene
//! and work from the next iteration on.

use super::connect::{Credentials, WorkerConn, connect};
use sppm_proto::pb::{self, coordinator_server::CoordinatorServer};
use std::sync::{Arc, Mutex};
use tonic::{Request, Response, Status};

/// Workers that joined and have not been taken into the render yet, and
/// the listener's health (`grpc.health.v1`).
#[derive(Clone, Default)]
pub struct Joined(
    Arc<Mutex<Vec<WorkerConn>>>,
    Arc<tokio::sync::Notify>,
    Option<sppm_proto::serve::Health>,
    Arc<std::sync::atomic::AtomicBool>,
);

impl Joined {
    /// The render takes no more workers (its last iteration is done): joins
    /// are refused, and the health service says NOT_SERVING, which is how a
    /// joined worker and a probe learn that the render is over.
    pub async fn close(&self) {
        self.3.store(true, std::sync::atomic::Ordering::SeqCst);
        if let Some(h) = &self.2 {
            h.set(false).await;
        }
    }

    fn closed(&self) -> bool {
        self.3.load(std::sync::atomic::Ordering::SeqCst)
    }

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
        if self.joined.closed() {
            return Err(Status::failed_precondition(
                "the render has finished: it takes no more workers",
            ));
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
/// runs), over TLS with `identity` when given, with the standard health
/// service beside: `sppm.v1.Coordinator` is SERVING while joins are taken.
pub async fn serve(
    listener: tokio::net::TcpListener,
    secret: &str,
    creds: Credentials,
    identity: Option<tonic::transport::Identity>,
) -> Result<Joined, tonic::transport::Error> {
    let (health, health_svc) =
        sppm_proto::serve::health(pb::coordinator_server::SERVICE_NAME).await;
    let joined = Joined(
        Default::default(),
        Default::default(),
        Some(health),
        Default::default(),
    );
    let svc = Service {
        joined: joined.clone(),
        creds,
        secret: Arc::from(secret),
    };
    use sppm_proto::serve;
    let mut builder = serve::server(identity)?;
    if let Some(h) = &joined.2 {
        h.set(true).await;
    }
    tokio::spawn(
        builder
            .add_service(health_svc)
            .add_service(CoordinatorServer::new(svc).max_decoding_message_size(1 << 16))
            .serve_with_incoming(serve::incoming(listener, serve::MAX_CONNECTIONS)),
    );
    Ok(joined)
}

#[cfg(test)]
mod tests {
    use super::*;
    use tonic_health::pb::HealthCheckRequest;
    use tonic_health::pb::health_check_response::ServingStatus;
    use tonic_health::pb::health_client::HealthClient;

    /// SERVING while joins are taken; once the render closes, NOT_SERVING,
    /// and a join with the right token is refused, by name.
    #[tokio::test]
    async fn closing_turns_health_to_not_serving_and_refuses_joins() {
        let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let joined = serve(listener, "t", Credentials::default(), None)
            .await
            .unwrap();
        let url = format!("http://{addr}");
        let mut health = HealthClient::new(
            tonic::transport::Endpoint::from_shared(url.clone())
                .unwrap()
                .connect()
                .await
                .unwrap(),
        );
        let status = |r: Result<tonic::Response<tonic_health::pb::HealthCheckResponse>, Status>| {
            r.unwrap().into_inner().status()
        };
        let req = || HealthCheckRequest {
            service: "sppm.v1.Coordinator".into(),
        };
        assert_eq!(status(health.check(req()).await), ServingStatus::Serving);
        joined.close().await;
        assert_eq!(status(health.check(req()).await), ServingStatus::NotServing);

        let mut c = pb::coordinator_client::CoordinatorClient::connect(url)
            .await
            .unwrap();
        let mut join = Request::new(pb::JoinRequest {
            addr: "127.0.0.1:1".into(),
        });
        join.metadata_mut()
            .insert("authorization", "Bearer t".parse().unwrap());
        let refused = c.join(join).await.unwrap_err();
        assert_eq!(refused.code(), tonic::Code::FailedPrecondition);
        assert!(
            refused.message().contains("finished"),
            "{}",
            refused.message()
        );
    }
}
