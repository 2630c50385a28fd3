//! What every server of the project (a worker, a listening coordinator)
//! accepts: at most [`MAX_CONNECTIONS`] connections at once; each with at
//! most [`MAX_STREAMS`] calls at once (HTTP/2's own setting, which the
//! servers set); pings that free the connection of a peer that vanished
//! ([`KEEPALIVE`]). Before, a server took connections and streams without
//! bound, and one accept error (out of file descriptors) would have ended
//! its accept loop.
//!
//! Strangers cannot lock the real peer out (issue 45): 256 connections
//! that opened and sent nothing (no token is needed to open one) filled
//! every place, and the coordinator's own connection was the one closed.
//! Now a connection that sends nothing within [`FIRST_BYTES`] is closed,
//! and a new connection past the limit is taken by closing the one that
//! has been silent longest (one that never sent a byte first), not the
//! newcomer. A peer at work reads at least every [`KEEPALIVE`] (the
//! server's pings), so idle strangers go first.

use std::io;
use std::pin::Pin;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::task::{Context, Poll, Waker};
use std::time::{Duration, Instant};
use tokio::io::{AsyncRead, AsyncWrite, ReadBuf};
use tokio::net::{TcpListener, TcpStream};
use tokio::sync::mpsc;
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
/// A connection that has sent no byte this long after it was accepted is
/// closed: an HTTP/2 client (or a TLS one) speaks first, at once.
pub const FIRST_BYTES: Duration = Duration::from_secs(10);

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

/// One accepted connection as the accept loop sees it.
struct Place {
    /// Milliseconds from the registry's start to the last read that gave
    /// bytes; `u64::MAX` until the first.
    last_read: AtomicU64,
    accepted: u64,
    closed: AtomicBool,
    /// The connection's reader, woken to see `closed`.
    waker: Mutex<Option<Waker>>,
}

impl Place {
    fn close(&self) {
        self.closed.store(true, Ordering::Release);
        if let Some(w) = self.waker.lock().unwrap_or_else(|e| e.into_inner()).take() {
            w.wake();
        }
    }

    fn is_silent(&self) -> bool {
        self.last_read.load(Ordering::Acquire) == u64::MAX
    }

    /// The order places are shed in: never read first, then the longest
    /// since their last read, oldest first among equals.
    fn shed_key(&self) -> (bool, u64) {
        match self.last_read.load(Ordering::Acquire) {
            u64::MAX => (false, self.accepted),
            t => (true, t),
        }
    }
}

/// The places of one listener.
struct Places {
    start: Instant,
    open: Mutex<Vec<Arc<Place>>>,
}

impl Places {
    fn now(&self) -> u64 {
        self.start.elapsed().as_millis() as u64
    }

    /// A place for a new connection among at most `max` open ones: when
    /// all are taken, the one silent longest is closed for it. `None` only
    /// when the closed ones have not let go yet (as many again as `max`).
    fn take(&self, max: usize) -> Option<Arc<Place>> {
        let mut open = self.open.lock().unwrap_or_else(|e| e.into_inner());
        let live: Vec<&Arc<Place>> = open
            .iter()
            .filter(|p| !p.closed.load(Ordering::Acquire))
            .collect();
        if live.len() >= max
            && let Some(victim) = live.iter().min_by_key(|p| p.shed_key())
        {
            victim.close();
        }
        if open.len() >= 2 * max.max(1) {
            return None;
        }
        let place = Arc::new(Place {
            last_read: AtomicU64::new(u64::MAX),
            accepted: self.now(),
            closed: AtomicBool::new(false),
            waker: Mutex::new(None),
        });
        open.push(place.clone());
        Some(place)
    }

    fn release(&self, place: &Arc<Place>) {
        let mut open = self.open.lock().unwrap_or_else(|e| e.into_inner());
        open.retain(|p| !Arc::ptr_eq(p, place));
    }
}

/// An accepted connection, holding its place among [`MAX_CONNECTIONS`]
/// until it is dropped; closed (its reads and writes fail) when it is
/// shed or sends nothing for [`FIRST_BYTES`].
pub struct Counted {
    stream: TcpStream,
    place: Arc<Place>,
    places: Arc<Places>,
}

impl Drop for Counted {
    fn drop(&mut self) {
        self.places.release(&self.place);
    }
}

/// The connections `listener` accepts, at most `max` open at once (a new
/// one past them closes the one silent longest, see the module's words).
/// Accept errors (no file descriptors left) are waited out, not returned:
/// the server goes on. Connections have TCP_NODELAY: small calls are
/// answered at once (Nagle's algorithm and delayed ACKs added ~40 ms to
/// every round trip).
pub fn incoming(listener: TcpListener, max: usize) -> ReceiverStream<io::Result<Counted>> {
    incoming_with(listener, max, FIRST_BYTES)
}

/// [`incoming`] with the first bytes' deadline `first_bytes`.
pub fn incoming_with(
    listener: TcpListener,
    max: usize,
    first_bytes: Duration,
) -> ReceiverStream<io::Result<Counted>> {
    let (tx, rx) = mpsc::channel(16);
    let places = Arc::new(Places {
        start: Instant::now(),
        open: Mutex::new(Vec::new()),
    });
    tokio::spawn(async move {
        loop {
            let stream = match listener.accept().await {
                Ok((s, _)) => s,
                Err(_) => {
                    tokio::time::sleep(Duration::from_millis(100)).await;
                    continue;
                }
            };
            let Some(place) = places.take(max) else {
                drop(stream);
                continue;
            };
            let _ = stream.set_nodelay(true);
            let silent = Arc::downgrade(&place);
            tokio::spawn(async move {
                tokio::time::sleep(first_bytes).await;
                if let Some(p) = silent.upgrade().filter(|p| p.is_silent()) {
                    p.close();
                }
            });
            let counted = Counted {
                stream,
                place,
                places: places.clone(),
            };
            if tx.send(Ok(counted)).await.is_err() {
                return;
            }
        }
    });
    ReceiverStream::new(rx)
}

fn shed() -> io::Error {
    io::Error::new(
        io::ErrorKind::ConnectionAborted,
        "closed: silent while other connections waited",
    )
}

impl AsyncRead for Counted {
    fn poll_read(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &mut ReadBuf<'_>,
    ) -> Poll<io::Result<()>> {
        let me = self.get_mut();
        if me.place.closed.load(Ordering::Acquire) {
            return Poll::Ready(Err(shed()));
        }
        *me.place.waker.lock().unwrap_or_else(|e| e.into_inner()) = Some(cx.waker().clone());
        let before = buf.filled().len();
        let r = Pin::new(&mut me.stream).poll_read(cx, buf);
        if matches!(r, Poll::Ready(Ok(()))) && buf.filled().len() > before {
            me.place.last_read.store(me.places.now(), Ordering::Release);
        }
        r
    }
}

impl AsyncWrite for Counted {
    fn poll_write(
        self: Pin<&mut Self>,
        cx: &mut Context<'_>,
        buf: &[u8],
    ) -> Poll<io::Result<usize>> {
        let me = self.get_mut();
        if me.place.closed.load(Ordering::Acquire) {
            return Poll::Ready(Err(shed()));
        }
        Pin::new(&mut me.stream).poll_write(cx, buf)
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
        let me = self.get_mut();
        if me.place.closed.load(Ordering::Acquire) {
            return Poll::Ready(Err(shed()));
        }
        Pin::new(&mut me.stream).poll_write_vectored(cx, bufs)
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

    async fn closed(c: &mut TcpStream) -> bool {
        let mut byte = [0u8; 1];
        let read = tokio::time::timeout(Duration::from_secs(5), c.read(&mut byte)).await;
        matches!(read, Ok(Ok(0)) | Ok(Err(_)))
    }

    /// Holds every accepted connection and keeps reading it (as hyper
    /// does), so that a shed one sees its read fail and is dropped.
    fn hold(mut accepted: ReceiverStream<io::Result<Counted>>) {
        tokio::spawn(async move {
            while let Some(Ok(mut c)) = accepted.next().await {
                tokio::spawn(async move {
                    let mut buf = [0u8; 64];
                    while matches!(c.read(&mut buf).await, Ok(n) if n > 0) {}
                });
            }
        });
    }

    /// Three places, taken by two silent connections and one that spoke:
    /// a fourth is taken by closing the oldest silent one, a fifth the
    /// other; the one that spoke stays. Places come back when dropped.
    #[tokio::test]
    async fn a_new_connection_sheds_the_one_silent_longest() {
        let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        hold(incoming_with(listener, 3, Duration::from_secs(60)));
        let mut silent_a = TcpStream::connect(addr).await.unwrap();
        tokio::time::sleep(Duration::from_millis(50)).await;
        let mut silent_b = TcpStream::connect(addr).await.unwrap();
        let mut talker = TcpStream::connect(addr).await.unwrap();
        tokio::io::AsyncWriteExt::write_all(&mut talker, b"hello")
            .await
            .unwrap();
        tokio::time::sleep(Duration::from_millis(100)).await;
        let _fourth = TcpStream::connect(addr).await.unwrap();
        assert!(closed(&mut silent_a).await, "the oldest silent one stayed");
        let _fifth = TcpStream::connect(addr).await.unwrap();
        assert!(closed(&mut silent_b).await, "the other silent one stayed");
        let mut byte = [0u8; 1];
        let read = tokio::time::timeout(Duration::from_millis(500), talker.read(&mut byte)).await;
        assert!(
            read.is_err(),
            "the connection that spoke was closed: {read:?}"
        );
    }

    /// A connection that sends nothing is closed after the first bytes'
    /// deadline; one that spoke is not.
    #[tokio::test]
    async fn a_silent_connection_is_closed_after_its_deadline() {
        let listener = TcpListener::bind("127.0.0.1:0").await.unwrap();
        let addr = listener.local_addr().unwrap();
        hold(incoming_with(listener, 8, Duration::from_millis(300)));
        let mut silent = TcpStream::connect(addr).await.unwrap();
        let mut talker = TcpStream::connect(addr).await.unwrap();
        tokio::io::AsyncWriteExt::write_all(&mut talker, b"hello")
            .await
            .unwrap();
        assert!(
            closed(&mut silent).await,
            "the silent connection stayed open"
        );
        let mut byte = [0u8; 1];
        let read = tokio::time::timeout(Duration::from_millis(500), talker.read(&mut byte)).await;
        assert!(
            read.is_err(),
            "the connection that spoke was closed: {read:?}"
        );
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
