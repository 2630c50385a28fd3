//! `sppm-worker`: serves the tracing core over gRPC.
//!
//! Prints the address it bound on the first line of standard output, so a
//! coordinator (or a person) that asked for port 0 learns the port.

use clap::Parser;
use std::io::Write;

#[derive(Parser, Debug)]
#[command(
    name = "sppm-worker",
    version,
    about = "A render worker for the sppm coordinator"
)]
struct Args {
    /// Address to listen on (port 0: any free port).
    #[arg(long, default_value = "127.0.0.1:0")]
    listen: std::net::SocketAddr,
    /// The render's shared secret; only a coordinator presenting it is served
    /// [default: none, any coordinator is served].
    #[arg(long, env = "SPPM_TOKEN", hide_env_values = true, value_parser = sppm_proto::token::TokenParser)]
    token: Option<String>,
    /// Serve any coordinator that reaches a non-loopback --listen address,
    /// without a token. Without this, such a worker is refused: whoever
    /// reaches it could have it trace for hours, or decode requests as
    /// large as a scene (512 MiB, from a few KB compressed).
    #[arg(long, conflicts_with = "token")]
    open: bool,
    /// Join the render of the coordinator listening at this host:port (`sppm render --listen`).
    #[arg(long)]
    join: Option<String>,
    /// The address the coordinator should call back [default: the bound address].
    #[arg(long, requires = "join")]
    advertise: Option<String>,
    /// With --join: how long to keep trying a coordinator that cannot be reached (not up yet, or restarting), in seconds.
    #[arg(long, default_value_t = 120.0, requires = "join", value_parser = seconds)]
    join_wait: f64,
    /// With --join: exit (status 0) when the render is over: the coordinator says so (its health turns NOT_SERVING),
    /// or it is gone for --join-wait. Workers run as a batch job of their own end with the render.
    #[arg(long, requires = "join")]
    exit_when_done: bool,
    /// After SIGTERM or Ctrl-C, the seconds calls in flight may take to finish (each stops early once its caller is
    /// gone); then the worker exits whatever is left.
    #[arg(long, default_value_t = 20.0, value_parser = seconds)]
    grace: f64,
    /// TLS certificate and key (PEM) to serve with.
    #[arg(long, requires = "tls_key")]
    tls_cert: Option<std::path::PathBuf>,
    #[arg(long, requires = "tls_cert")]
    tls_key: Option<std::path::PathBuf>,
    /// CA certificate (PEM) of the coordinator to --join over TLS.
    #[arg(long, requires = "join")]
    tls_ca: Option<std::path::PathBuf>,
    /// Name to check the coordinator's certificate against [default: its host].
    #[arg(long, requires = "tls_ca")]
    tls_domain: Option<String>,
    /// Fault injection for tests: corrupt every photon partial this worker answers with.
    #[arg(long, hide = true)]
    corrupt_deltas: bool,
    /// Fault injection for tests: exit when relaying an aggregation tree's
    /// partials, once the children's are taken.
    #[arg(long, hide = true)]
    exit_after_relaying: bool,
    /// Fault injection for tests: the first partial taken from this worker waits this many ms.
    #[arg(long, hide = true)]
    stall_first_partial_ms: Option<u64>,
    /// Fault injection for tests: the first BeginIteration this worker gets waits this many ms.
    #[arg(long, hide = true)]
    stall_first_begin_ms: Option<u64>,
    /// Fault injection for tests: the first N photon batches and tiles
    /// this worker is given fail as UNAVAILABLE (a transient fault).
    #[arg(long, hide = true, default_value_t = 0)]
    fail_first_calls: u32,
    /// Fault injection for tests: refuse every BeginIteration as invalid.
    #[arg(long, hide = true)]
    refuse_begin: bool,
    /// Fault injection for tests: report an infinite scene diameter.
    #[arg(long, hide = true)]
    infinite_diameter: bool,
    /// For tests: say this protocol version in Hello, as another build would.
    #[arg(long, hide = true)]
    announce_protocol: Option<u32>,
    /// For tests: say this numerics version in Hello, as another build would.
    #[arg(long, hide = true)]
    announce_numerics: Option<u32>,
    /// Fault injection for tests: RPC:N exits when the N-th call of RPC
    /// (RenderTile, TracePhotonMap, IrradianceRecords, BeginIteration,
    /// TracePhotons, TakePartial) arrives, as a worker killed mid-pass.
    #[arg(long, hide = true, value_parser = crash_on)]
    crash_on: Option<(sppm_worker::service::Rpc, u32)>,
    /// Rendering threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Serve N replay workers instead, on N ports of --listen's address, one
    /// address per line: a load generator for the coordinator (`sppm bench
    /// scaling --replay`). They trace the first iteration once, then answer
    /// with what it gave; the image they make means nothing.
    #[arg(long, value_name = "N", value_parser = clap::value_parser!(u32).range(1..=4096))]
    replay: Option<u32>,
    /// Photons a replay worker's recorded partial sums (what each pretends
    /// to trace an iteration).
    #[arg(long, default_value_t = 262_144, requires = "replay", value_parser = clap::value_parser!(u32).range(1..))]
    replay_photons: u32,
    /// Exit when standard input closes: how a coordinator that spawned this
    /// worker makes sure it never outlives it, even after a kill -9.
    #[arg(long, hide = true)]
    exit_with_stdin: bool,
}

/// `RPC:N`, N from 1.
fn crash_on(s: &str) -> Result<(sppm_worker::service::Rpc, u32), String> {
    let (rpc, n) = s.split_once(':').ok_or("expected RPC:N")?;
    let n: u32 = n.parse().map_err(|e| format!("{n:?}: {e}"))?;
    if n == 0 {
        return Err("N counts calls from 1".into());
    }
    use sppm_worker::service::Rpc;
    let rpc = match rpc {
        "RenderTile" => Rpc::RenderTile,
        "TracePhotonMap" => Rpc::TracePhotonMap,
        "IrradianceRecords" => Rpc::IrradianceRecords,
        "BeginIteration" => Rpc::BeginIteration,
        "ShareVisiblePoints" => Rpc::ShareVisiblePoints,
        "TracePhotons" => Rpc::TracePhotons,
        "TakePartial" => Rpc::TakePartial,
        _ => return Err(format!("{rpc:?} is no RPC a worker can crash in")),
    };
    Ok((rpc, n))
}

/// A non-negative, finite number of seconds.
fn seconds(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(v),
        _ => Err(format!(
            "{s:?} is not a number of seconds (finite, at least 0)"
        )),
    }
}

#[tokio::main]
async fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let args = Args::parse();
    check(&args);
    if let Some(n) = args.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .ok();
    }
    let mut listeners = bind(&args).await;
    let addr = listeners[0]
        .local_addr()
        .expect("bound socket has an address");
    if args.exit_with_stdin {
        exit_with_stdin();
    }
    if args.token.is_none() {
        eprintln!(
            "warning: no --token (or SPPM_TOKEN): serving any coordinator that can reach {addr}"
        );
    }
    let (identity, join_tls) = tls(&args);
    if let Some(coordinator) = args.join.clone() {
        spawn_join(sppm_worker::service::JoinOptions {
            coordinator,
            advertise: args.advertise.clone().unwrap_or_else(|| addr.to_string()),
            token: args.token.clone(),
            tls: join_tls,
            wait: std::time::Duration::from_secs_f64(args.join_wait),
            follow: args.exit_when_done,
        });
    }
    if args.replay.is_some() {
        let r = sppm_worker::service::run_replay(
            listeners,
            args.token,
            args.replay_photons,
            shutdown(),
        );
        if let Err(e) = r.await {
            eprintln!("error: replay server failed: {e}");
            std::process::exit(1);
        }
        return;
    }
    let listener = listeners.pop().expect("one listener");
    let grace = std::time::Duration::from_secs_f64(args.grace);
    if let Err(e) = sppm_worker::service::run(
        listener,
        serve_options(args, identity),
        shutdown_within(grace),
    )
    .await
    {
        eprintln!("error: worker server failed: {e}");
        std::process::exit(1);
    }
    // Not through the runtime's drop: it would wait for every blocking
    // task, a cancelled tile's included, however long (a coordinator gone
    // mid-render kept its worker tracing for over a minute).
    std::process::exit(0);
}

/// The combinations of flags that cannot serve, refused with exit code 2
/// before anything is bound.
fn check(args: &Args) {
    let refuse = |why: String| {
        eprintln!("error: {why}");
        std::process::exit(2);
    };
    if args.threads == Some(0) {
        refuse("--threads must be at least 1".into());
    }
    if args.token.is_none() && !args.open && !args.listen.ip().is_loopback() {
        refuse(format!(
            "--listen {} without --token (or SPPM_TOKEN) would serve anyone who reaches it; \
             give the render's token, or --open to mean it",
            args.listen
        ));
    }
    let servers = args.replay.unwrap_or(1);
    if servers > 1 && args.listen.port() != 0 {
        refuse(format!(
            "--replay {servers} needs --listen with port 0 (one free port each), not {}",
            args.listen
        ));
    }
    if args.replay.is_some() && (args.join.is_some() || args.tls_cert.is_some()) {
        refuse("replay workers neither --join nor serve TLS".into());
    }
}

/// One listener a server (`--replay N`: N), each address printed on its
/// own line of standard output, which whoever started us reads.
async fn bind(args: &Args) -> Vec<tokio::net::TcpListener> {
    let mut listeners = Vec::new();
    for _ in 0..args.replay.unwrap_or(1) {
        match tokio::net::TcpListener::bind(args.listen).await {
            Ok(l) => listeners.push(l),
            Err(e) => {
                eprintln!("error: cannot listen on {}: {e}", args.listen);
                std::process::exit(1);
            }
        }
    }
    for l in &listeners {
        println!("{}", l.local_addr().expect("bound socket has an address"));
    }
    std::io::stdout().flush().ok();
    listeners
}

/// Exits once standard input closes: the parent is gone (or let go of
/// us), so stop at once, in-flight work included; nobody is left to
/// receive it. On a thread of its own: a task of the runtime stopped with
/// the runtime, which then waited for the calls in flight.
fn exit_with_stdin() {
    std::thread::spawn(|| {
        use std::io::Read;
        let mut buf = [0u8; 64];
        let mut stdin = std::io::stdin();
        while matches!(stdin.read(&mut buf), Ok(n) if n > 0) {}
        std::process::exit(0);
    });
}

/// [`shutdown`], and from then on at most `grace` for the calls in
/// flight: after it the process exits (on a thread of its own, which no
/// busy runtime can hold up).
async fn shutdown_within(grace: std::time::Duration) {
    shutdown().await;
    std::thread::spawn(move || {
        std::thread::sleep(grace);
        eprintln!(
            "sppm-worker: calls still in flight {} s after the signal; exiting",
            grace.as_secs_f64()
        );
        std::process::exit(0);
    });
}

/// Ctrl-C, or SIGTERM (what Kubernetes sends a pod it deletes): calls in
/// flight are answered, then the server stops.
async fn shutdown() {
    let term = async {
        use tokio::signal::unix::{SignalKind, signal};
        match signal(SignalKind::terminate()) {
            Ok(mut t) => {
                t.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    tokio::select! {
        _ = tokio::signal::ctrl_c() => {}
        _ = term => {}
    }
}

/// The server's TLS identity (`--tls-cert`, `--tls-key`) and the joining
/// client's (`--tls-ca`, `--tls-domain`), each file read or the worker
/// exits naming it.
fn tls(
    args: &Args,
) -> (
    Option<tonic::transport::Identity>,
    Option<tonic::transport::ClientTlsConfig>,
) {
    let read = |p: &std::path::Path| {
        std::fs::read(p).unwrap_or_else(|e| {
            eprintln!("error: {}: cannot read: {e}", p.display());
            std::process::exit(1)
        })
    };
    let identity = match (&args.tls_cert, &args.tls_key) {
        (Some(c), Some(k)) => Some(tonic::transport::Identity::from_pem(read(c), read(k))),
        _ => None,
    };
    let join_tls = args.tls_ca.as_deref().map(|ca| {
        let cfg = tonic::transport::ClientTlsConfig::new()
            .ca_certificate(tonic::transport::Certificate::from_pem(read(ca)));
        match &args.tls_domain {
            Some(d) => cfg.domain_name(d.clone()),
            None => cfg,
        }
    });
    (identity, join_tls)
}

/// Joins the coordinator once the server is up (it calls back), and with
/// `--exit-when-done` follows it to the render's end.
fn spawn_join(options: sppm_worker::service::JoinOptions) {
    tokio::spawn(async move {
        match sppm_worker::service::join_and_follow(&options).await {
            Ok(m) if options.follow => {
                eprintln!("sppm-worker: {m}; exiting");
                std::process::exit(0);
            }
            Ok(m) => eprintln!("sppm-worker: {m}"),
            Err(e) => {
                eprintln!("error: {e}");
                std::process::exit(1);
            }
        }
    });
}

/// What the server is run with: the token, TLS, and the faults tests
/// inject.
fn serve_options(
    args: Args,
    identity: Option<tonic::transport::Identity>,
) -> sppm_worker::service::ServeOptions {
    sppm_worker::service::ServeOptions {
        token: args.token,
        identity,
        corrupt_deltas: args.corrupt_deltas,
        exit_after_relaying: args.exit_after_relaying,
        stall_first_partial: args
            .stall_first_partial_ms
            .map(std::time::Duration::from_millis),
        stall_first_begin: args
            .stall_first_begin_ms
            .map(std::time::Duration::from_millis),
        inject: sppm_worker::service::Inject {
            fail_first_calls: args.fail_first_calls,
            refuse_begin: args.refuse_begin,
            infinite_diameter: args.infinite_diameter,
            protocol: args.announce_protocol,
            numerics: args.announce_numerics,
            crash_on: args.crash_on,
        },
    }
}
