//! Reaching workers: local `sppm-worker` processes spawned on loopback
//! ports they report, or running workers named on the command line;
//! connected (every socket counted, see [`super::traffic`]), greeted and
//! given the scene.

use super::causes::{causes, status_text};
use super::traffic;

use sppm_proto::pb::{self, worker_client::WorkerClient};
use sppm_proto::{MAX_MESSAGE_BYTES, NUMERICS_VERSION, PROTOCOL_VERSION};
use std::path::PathBuf;
use std::time::Duration;
use tokio::io::AsyncBufReadExt;
use tonic::service::interceptor::InterceptedService;
use tonic::transport::Channel;

/// The render's shared secret, sent as `authorization: Bearer TOKEN` on
/// every call; a worker that has one serves no one without it.
#[derive(Clone, Debug, Default)]
pub struct Token(Option<tonic::metadata::AsciiMetadataValue>);

impl Token {
    pub fn new(secret: Option<&str>) -> Result<Token, ConnectError> {
        secret
            .map(|s| {
                format!("Bearer {s}")
                    .parse()
                    .map_err(|_| ConnectError::Token)
            })
            .transpose()
            .map(Token)
    }

    /// A fresh random token (128 bits from the OS-seeded hasher keys).
    pub fn random() -> String {
        use std::hash::{BuildHasher, Hasher};
        let mut out = String::new();
        for i in 0..2u64 {
            let mut h = std::collections::hash_map::RandomState::new().build_hasher();
            h.write_u64(i ^ std::process::id() as u64);
            out.push_str(&format!("{:016x}", h.finish()));
        }
        out
    }
}

impl tonic::service::Interceptor for Token {
    fn call(&mut self, mut req: tonic::Request<()>) -> Result<tonic::Request<()>, tonic::Status> {
        if let Some(t) = &self.0 {
            req.metadata_mut().insert("authorization", t.clone());
        }
        Ok(req)
    }
}

/// What a coordinator presents to its workers: the token, and TLS when
/// the workers serve it (`--tls-ca`, the CA that signed their certificates).
#[derive(Clone, Debug, Default)]
pub struct Credentials {
    pub token: Token,
    pub tls: Option<tonic::transport::ClientTlsConfig>,
}

/// TLS for calls to a server whose certificate `ca_pem` signed, checked
/// against `domain` (or the host the address names).
pub fn client_tls(ca_pem: &[u8], domain: Option<&str>) -> tonic::transport::ClientTlsConfig {
    let cfg = tonic::transport::ClientTlsConfig::new()
        .ca_certificate(tonic::transport::Certificate::from_pem(ca_pem));
    match domain {
        Some(d) => cfg.domain_name(d),
        None => cfg,
    }
}

/// A connected worker's client.
pub type Client = WorkerClient<InterceptedService<Channel, Token>>;

/// How long a spawned worker may take to print its address.
const SPAWN_TIMEOUT: Duration = Duration::from_secs(20);
const CONNECT_TIMEOUT: Duration = Duration::from_secs(10);
/// How long a worker may take to answer `Hello`, its first call: a peer
/// that accepted the connection and never answered hung the render.
pub const HELLO_TIMEOUT: Duration = Duration::from_secs(10);
/// How long a worker may take to load a scene: parsing, textures and the
/// BVH of a scene of millions of triangles take seconds; this is a worker
/// that is stuck.
pub const LOAD_TIMEOUT: Duration = Duration::from_secs(300);

#[derive(Debug, thiserror::Error)]
pub enum ConnectError {
    #[error("the token must be printable ASCII")]
    Token,
    #[error("cannot start local workers: {0}")]
    Spawn(String),
    #[error("worker {addr}: {message}")]
    Worker { addr: String, message: String },
    /// The scene itself was refused (the message names the file).
    #[error("{0}")]
    Scene(String),
}

/// One connected worker.
#[derive(Clone, Debug)]
pub struct WorkerConn {
    pub addr: String,
    /// Requests compressed by gRPC (zstd), one message at a time.
    pub client: Client,
    /// The same connection, requests sent as they are: for what is
    /// compressed once for every worker (the radii).
    pub plain: Client,
    pub threads: u32,
    /// The bytes this connection has moved, counted on the socket.
    pub wire: std::sync::Arc<traffic::Wire>,
}

/// Spawned workers; killed when dropped, and each also exits by itself
/// when its standard input (held here) closes, so none outlives us.
pub struct LocalWorkers {
    children: Vec<tokio::process::Child>,
}

impl Drop for LocalWorkers {
    fn drop(&mut self) {
        for c in &mut self.children {
            let _ = c.start_kill();
        }
    }
}

/// `sppm-worker` beside our own executable, or `$SPPM_WORKER`.
fn worker_binary() -> Result<PathBuf, ConnectError> {
    if let Some(p) = std::env::var_os("SPPM_WORKER") {
        return Ok(PathBuf::from(p));
    }
    let exe = std::env::current_exe().map_err(|e| ConnectError::Spawn(e.to_string()))?;
    let p = exe.with_file_name(format!("sppm-worker{}", std::env::consts::EXE_SUFFIX));
    if p.exists() {
        Ok(p)
    } else {
        Err(ConnectError::Spawn(format!(
            "{} not found (build it with `cargo build --release`, or set SPPM_WORKER)",
            p.display()
        )))
    }
}

/// Starts `n` local workers with `threads` rendering threads each and
/// returns them with the addresses they listen on.
pub async fn spawn_local(
    n: u32,
    threads: u32,
    token: &str,
) -> Result<(LocalWorkers, Vec<String>), ConnectError> {
    let mut local = LocalWorkers {
        children: Vec::new(),
    };
    let mut addrs = Vec::new();
    for _ in 0..n {
        let args = ["--threads".to_string(), threads.to_string()];
        let (child, a) = spawn_worker(&args, token, 1).await?;
        local.children.push(child);
        addrs.extend(a);
    }
    Ok((local, addrs))
}

/// Starts one process of `n` replay workers, a load generator (the
/// worker's `--replay`: they trace one iteration of `photons` photons for
/// real, then answer every iteration with it), and returns it with their
/// addresses.
pub async fn spawn_replay(
    n: u32,
    photons: u32,
    token: &str,
) -> Result<(LocalWorkers, Vec<String>), ConnectError> {
    let args = [
        "--replay".to_string(),
        n.to_string(),
        "--replay-photons".to_string(),
        photons.to_string(),
    ];
    let (child, addrs) = spawn_worker(&args, token, n).await?;
    Ok((
        LocalWorkers {
            children: vec![child],
        },
        addrs,
    ))
}

/// Spawns `sppm-worker` with `args` and reads the `lines` addresses it
/// prints.
async fn spawn_worker(
    args: &[String],
    token: &str,
    lines: u32,
) -> Result<(tokio::process::Child, Vec<String>), ConnectError> {
    let bin = worker_binary()?;
    let mut child = tokio::process::Command::new(&bin)
        .args(["--listen", "127.0.0.1:0", "--exit-with-stdin"])
        .args(args)
        // In the environment, not argv: `ps` shows arguments to everyone.
        .env("SPPM_TOKEN", token)
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .kill_on_drop(true)
        .spawn()
        .map_err(|e| ConnectError::Spawn(format!("{}: {e}", bin.display())))?;
    let stdout = child.stdout.take().expect("piped stdout");
    let mut reader = tokio::io::BufReader::new(stdout);
    let mut addrs = Vec::new();
    for _ in 0..lines {
        let mut line = String::new();
        match tokio::time::timeout(SPAWN_TIMEOUT, reader.read_line(&mut line)).await {
            Ok(Ok(n)) if n > 0 => addrs.push(line.trim().to_string()),
            Ok(Ok(_)) => {
                return Err(ConnectError::Spawn(
                    "a worker exited before printing its address".into(),
                ));
            }
            Ok(Err(e)) => return Err(ConnectError::Spawn(e.to_string())),
            Err(_) => {
                return Err(ConnectError::Spawn(
                    "a worker did not print its address in time".into(),
                ));
            }
        }
    }
    Ok((child, addrs))
}

/// Connects to a worker and checks that it speaks our protocol.
pub async fn connect(addr: &str, creds: &Credentials) -> Result<WorkerConn, ConnectError> {
    let err = |message: String| ConnectError::Worker {
        addr: addr.to_string(),
        message,
    };
    sppm_proto::token::check_scheme(addr, creds.tls.is_some()).map_err(|e| err(e.to_string()))?;
    let scheme = if creds.tls.is_some() { "https" } else { "http" };
    let uri = if addr.contains("://") {
        addr.to_string()
    } else {
        format!("{scheme}://{addr}")
    };
    let mut endpoint = Channel::from_shared(uri)
        .map_err(|e| err(format!("not a valid address: {e}")))?
        .connect_timeout(CONNECT_TIMEOUT)
        .tcp_nodelay(true);
    if let Some(tls) = &creds.tls {
        endpoint = endpoint
            .tls_config(tls.clone())
            .map_err(|e| err(format!("TLS: {e}")))?;
    }
    let counter = std::sync::Arc::new(traffic::Wire::default());
    let c = counter.clone();
    let channel = endpoint
        .connect_with_connector(tower::service_fn(move |uri| {
            traffic::connect(uri, c.clone())
        }))
        .await
        .map_err(|e| err(format!("cannot connect: {}", causes(&e))))?;
    let plain = WorkerClient::with_interceptor(channel, creds.token.clone())
        .max_decoding_message_size(MAX_MESSAGE_BYTES)
        .max_encoding_message_size(MAX_MESSAGE_BYTES)
        .accept_compressed(tonic::codec::CompressionEncoding::Zstd);
    let mut client = plain
        .clone()
        .send_compressed(tonic::codec::CompressionEncoding::Zstd);
    let hello = tokio::time::timeout(HELLO_TIMEOUT, client.hello(pb::HelloRequest {}))
        .await
        .map_err(|_| {
            err(format!(
                "connected, but did not answer Hello within {} s",
                HELLO_TIMEOUT.as_secs()
            ))
        })?
        .map_err(|s| err(format!("hello failed: {}", status_text(&s))))?
        .into_inner();
    if hello.protocol_version != PROTOCOL_VERSION {
        return Err(err(format!(
            "speaks protocol {}, this coordinator {}",
            hello.protocol_version, PROTOCOL_VERSION
        )));
    }
    if hello.numerics_version != NUMERICS_VERSION {
        return Err(err(format!(
            "computes numerics version {}, this coordinator {}: a build whose images differ, \
             so its photons would add up to neither build's image",
            hello.numerics_version, NUMERICS_VERSION
        )));
    }
    Ok(WorkerConn {
        addr: addr.to_string(),
        client,
        plain,
        threads: hello.threads,
        wire: counter,
    })
}

/// Makes the scene current on a worker, sending its bytes only if the
/// worker does not have it cached.
pub async fn load_scene(
    w: &mut WorkerConn,
    bundle: &pb::SceneBundle,
    hash: &[u8; 32],
) -> Result<pb::SceneInfo, ConnectError> {
    let addr = w.addr.clone();
    tokio::time::timeout(LOAD_TIMEOUT, load_scene_now(w, bundle, hash))
        .await
        .map_err(|_| ConnectError::Worker {
            addr,
            message: format!("did not load the scene within {} s", LOAD_TIMEOUT.as_secs()),
        })?
}

/// [`load_scene`] without its deadline.
async fn load_scene_now(
    w: &mut WorkerConn,
    bundle: &pb::SceneBundle,
    hash: &[u8; 32],
) -> Result<pb::SceneInfo, ConnectError> {
    let by_hash = pb::LoadSceneRequest {
        scene_hash: hash.to_vec().into(),
        bundle: None,
    };
    let reply = match w.client.load_scene(by_hash).await {
        Ok(r) => r,
        Err(s) if s.code() == tonic::Code::NotFound => {
            let full = pb::LoadSceneRequest {
                scene_hash: hash.to_vec().into(),
                bundle: Some(bundle.clone()),
            };
            w.client
                .load_scene(full)
                .await
                .map_err(|s| match s.code() {
                    tonic::Code::InvalidArgument => ConnectError::Scene(s.message().to_string()),
                    _ => ConnectError::Worker {
                        addr: w.addr.clone(),
                        message: format!("loading the scene failed: {}", status_text(&s)),
                    },
                })?
        }
        Err(s) => {
            return Err(ConnectError::Worker {
                addr: w.addr.clone(),
                message: format!("loading the scene failed: {}", status_text(&s)),
            });
        }
    };
    let info = reply.into_inner();
    let named = (info.scene_hash.as_ref() == hash.as_slice())
        .then_some(())
        .ok_or_else(|| "the info of another scene".to_string());
    named
        .and_then(|_| check_info(&info))
        .map_err(|message| ConnectError::Worker {
            addr: w.addr.clone(),
            message: format!("answered a scene no scene can be: {message}"),
        })?;
    Ok(info)
}

/// What a worker says of the scene, as far as it can be checked here: a
/// render sized by an infinite scene diameter (whose radii then are
/// infinite too) was lost to one faulty worker's answer.
fn check_info(i: &pb::SceneInfo) -> Result<(), String> {
    let positive = |v: f64| v.is_finite() && v > 0.0;
    if !positive(i.scene_diameter) {
        return Err(format!("scene_diameter {}", i.scene_diameter));
    }
    if !positive(i.aspect_ratio as f64) {
        return Err(format!("aspect_ratio {}", i.aspect_ratio));
    }
    if !(i.light_power.is_finite() && i.light_power >= 0.0) {
        return Err(format!("light_power {}", i.light_power));
    }
    Ok(())
}

/// Whether two workers' infos describe the same scene (warnings aside).
pub fn same_scene(a: &pb::SceneInfo, b: &pb::SceneInfo) -> bool {
    (a.triangles, a.emissive_triangles, a.punctual_lights)
        == (b.triangles, b.emissive_triangles, b.punctual_lights)
        && a.scene_diameter.to_bits() == b.scene_diameter.to_bits()
        && a.aspect_ratio.to_bits() == b.aspect_ratio.to_bits()
        && a.light_power.to_bits() == b.light_power.to_bits()
}
