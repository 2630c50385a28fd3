//! What every server of the project (a worker, a listening coordinator)
//! accepts: at most [`MAX_CONNECTIONS`] connections at once, one more
//! closed at once; each with at most [`MAX_STREAMS`] calls at once
//! (HTTP/2's own setting, which the servers set); pings that free the
//! connection of a peer that vanished ([`KEEPALIVE`]). Before, a server
//! took connections and streams without bound, and one accept error (out
//! of file descriptors) would have ended its accept loop.

use std::io;
use std::pin::Pin;
use std::sync::Arc;
use std::task::{Context, Poll};
use std::time::Duration;
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::{OwnedSemaphorePermit, Semaphore, mpsc};
use tokio_stream::wrappers::ReceiverStream;

/// Connections a server holds at once. A coordinator holds one to each
/// worker, and a relay one to each child: a few dozen at most.
pub const MAX_CONNECTIONS: usize = 256;
/// Calls at once on one connection (a coordinator has two photon batches
/// and a broadcast out to a worker at a time).
pub const MAX_STREAMS: u32 = 64;
/// A connection with no traffic is pinged this often, and closed when a
/// ping is not answered within [`KEEPALIVE_TIMEOUT`].
pub const KEEPALIVE: Duration = Duration::from_secs(30);
pub const KEEPALIVE_TIMEOUT: Duration = Duration::from_secs(20);

/// The gRPC server builder every listening process uses (a worker, and a
/// coordinator taking joins): the stream and keep-alive limits above, over
/// TLS with `identity` when given.
pub fn server(
    identity: Option<tonic::transport::Identity>,
) -> Result<tonic::transport::Server, tonic::transport::Error> {
    let builder = tonic::transport::Server::builder()
        .max_concurrent_streams(Some(MAX_STREAMS))
        .http2_keepalive_interval(Some(KEEPALIVE))
        .http2_keepalive_timeout(Some(KEEPALIVE_TIMEOUT));
    match identity {
        Some(id) => builder.tls_config(tonic::transport::ServerTlsConfig::new().identity(id)),
        None => Ok(builder),
    }
}

/// An accepted connection, holding its place among [`MAX_CONNECTIONS`]
/// until it is dropped.
pub struct Counted {
    stream: TcpStream,
    _place: OwnedSemaphorePermit,
}

/// The connections `listener` accepts, at most `max` open at once: one
/// past them is closed as soon as it is accepted. Accept errors (no file
/// descriptors left) are waited out, not returned: the server goes on.
/// Connections have TCP_NODELAY: small calls are answered at once
/// (Nagle's algorithm and delayed ACKs added ~40 ms to every round trip).
pub fn incoming(listener: TcpListener, max: usize) -> ReceiverStream<io::Result<Counted>> {
    let (tx, rx) = mpsc::channel(16);
    let places = Arc::new(Semaphore::new(max));
    tokio::spawn(async move {
        loop {
            let stream = match listener.accept().await {
                Ok((s, _)) => s,
                Err(_) => {
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                }
            };
            let Ok(place) = places.clone().try_acquire_owned() else {
                drop(stream);
                continue;
            };
            let _ = stream.set_nodelay(true);
            let counted = Counted {
                stream,
                _place: place,
            };
            if tx.send(Ok(counted)).await.is_err() {
                return;
            }
        }
    });
    ReceiverStream::new(rx)
}

impl AsyncRead for Counted {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().stream).poll_read(cx, buf)
    }
}

impl AsyncWrite for Counted {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.get_mut().stream).poll_write(cx, buf)
    }

    fn poll_flush(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().stream).poll_flush(cx)
    }

    fn poll_shutdown(self: Pin<&mut Self>, cx: &mut Context<'_>) -> Poll<io::Result<()>> {
        Pin::new(&mut self.get_mut().stream).poll_shutdown(cx)
    }

    fn poll_write_vectored(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        bufs: &[io::IoSlice<'_>],
    ) -> Poll<io::Result<usize>> {
        Pin::new(&mut self.get_mut().stream).poll_write_vectored(cx, bufs)
    }

    fn is_write_vectored(&self) -> bool {
        self.stream.is_write_vectored()
    }
}

impl tonic::transport::server::Connected for Counted {
    type ConnectInfo = tonic::transport::server::TcpConnectInfo;

    fn connect_info(&self) -> Self::ConnectInfo {
        self.stream.connect_info()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tokio::io::AsyncReadExt;
    use tokio_stream::StreamExt;

    /// Three places: the fourth connection is closed at once (its reads
    /// end), and once one of the three is dropped a new one is taken.
    #[tokio::test]
    async fn connections_past_the_limit_are_closed_and_places_come_back() {
        let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        let mut accepted = incoming(listener, 3);
        let mut clients = Vec::new();
        let mut held = Vec::new();
        for _ in 0..3 {
            clients.push(TcpStream::connect(addr).await.unwrap());
            held.push(accepted.next().await.unwrap().unwrap());
        }
        let mut fourth = TcpStream::connect(addr).await.unwrap();
        let mut byte = [0u8; 1];
        let read = tokio::time::timeout(Duration::from_secs(5), fourth.read(&mut byte)).await;
        assert!(
            matches!(read, Ok(Ok(0)) | Ok(Err(_))),
            "the connection past the limit was not closed: {read:?}"
        );
        drop(held.pop());
        let _fifth = TcpStream::connect(addr).await.unwrap();
        let next = tokio::time::timeout(Duration::from_secs(5), accepted.next()).await;
        assert!(matches!(next, Ok(Some(Ok(_)))), "no place came back");
    }
}

/// The standard gRPC health service (`grpc.health.v1.Health`, what
/// Kubernetes' gRPC probes and `grpc_health_probe` call) for a server whose
/// main service is `service` (its full name, `sppm.v1.Worker`). It is
/// served beside the main service but outside its token check: a probe
/// presents no token, and learns only SERVING or NOT_SERVING.
#[derive(Clone)]
pub struct Health {
    reporter: tonic_health::server::HealthReporter,
    service: &'static str,
}

/// [`Health`], starting NOT_SERVING for `service` (and SERVING for the
/// server as a whole, ""), and the gRPC service to add to the server.
pub async fn health(
    service: &'static str,
) -> (
    Health,
    tonic_health::pb::health_server::HealthServer<impl tonic_health::pb::health_server::Health>,
) {
    let (reporter, server) = tonic_health::server::health_reporter();
    let h = Health { reporter, service };
    h.set(false).await;
    (h, server)
}

impl Health {
    /// SERVING (`true`) or NOT_SERVING for the main service; the server as
    /// a whole ("") follows it once the main service has stopped for good
    /// ([`Health::stopping`]).
    pub async fn set(&self, serving: bool) {
        use tonic_health::ServingStatus::{NotServing, Serving};
        let status = if serving { Serving } else { NotServing };
        self.reporter.set_service_status(self.service, status).await;
    }

    /// The server is shutting down: NOT_SERVING for everything, then the
    /// statuses are dropped, which ends every `Watch` stream once it has
    /// sent NOT_SERVING (a stream left open would hold the graceful
    /// shutdown, which waits for every call, forever).
    pub async fn stopping(&self) {
        use tonic_health::ServingStatus::NotServing;
        self.set(false).await;
        self.reporter.set_service_status("", NotServing).await;
        let mut r = self.reporter.clone();
        r.clear_service_status(self.service).await;
        r.clear_service_status("").await;
    }
}
