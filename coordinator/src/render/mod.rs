//! `sppm render`: from the command line to the image on disk.

use crate::cli::{Integrator, RenderArgs};
use crate::cluster::{
    Cluster, ClusterError, ConnectError, Credentials, Deadline, Setup, Token, WorkerStats, connect,
    join,
};
use crate::output::{self, FileError, Image};
use crate::settings::{self, SettingsError};
use sppm_proto::bundle::BundleError;
use sppm_proto::pb;
use std::time::Instant;

mod aovs;
mod paths;
mod progressive;
mod tiled;
pub use progressive::{error_files, write_outputs};
use progressive::{live_views, progressive};

/// Why a render failed: each a one-line message naming the culprit.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(transparent)]
    Bundle(#[from] BundleError),
    #[error(transparent)]
    Cluster(#[from] ClusterError),
    #[error(transparent)]
    Connect(#[from] ConnectError),
    #[error(transparent)]
    Write(#[from] output::WriteError),
    #[error(transparent)]
    Run(#[from] crate::sppm::run::RunError),
    #[error(transparent)]
    Checkpoint(#[from] crate::sppm::checkpoint::CheckpointError),
    #[error(transparent)]
    Settings(#[from] SettingsError),
    #[error(transparent)]
    File(#[from] FileError),
    #[error("--listen {addr}: {message}")]
    Listen { addr: String, message: String },
    /// `--metrics` or `--status` (`flag`) cannot listen on `addr`.
    #[error("{flag} {addr}: {message}")]
    Serve {
        flag: &'static str,
        addr: String,
        message: String,
    },
    /// Flags that do not go together.
    #[error("{0}")]
    Usage(String),
}

/// A flag raised by Ctrl-C or SIGTERM: the render stops after the current
/// iteration, checkpointed.
fn stop_on_signal() -> std::sync::Arc<std::sync::atomic::AtomicBool> {
    let flag = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let f = flag.clone();
    tokio::spawn(async move {
        let mut term =
            tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()).ok();
        let term = async {
            match term.as_mut() {
                Some(t) => {
                    t.recv().await;
                }
                None => std::future::pending::<()>().await,
            }
        };
        tokio::select! {
            _ = tokio::signal::ctrl_c() => {},
            _ = term => {},
        }
        tracing::warn!("stopping after this iteration");
        f.store(true, std::sync::atomic::Ordering::SeqCst);
    });
    flag
}

/// What a finished render reports.
#[derive(Debug)]
pub struct Summary {
    pub width: u32,
    pub height: u32,
    pub seconds: f64,
    /// Camera samples (pt) or photons (sppm, ppm).
    pub samples: u64,
    pub iterations: u64,
    pub workers: Vec<WorkerStats>,
    pub warnings: Vec<String>,
    /// Stopped by Ctrl-C or SIGTERM (after a checkpoint, when one was asked for).
    pub interrupted: bool,
    /// What the integrator reports beyond the counts (pm: its maps).
    pub notes: Vec<String>,
}

/// The cluster `args` asks for: spawned local workers (with a token of
/// their own unless one is given), or workers elsewhere (`--connect`,
/// `--listen`) shown the token and, with `--tls-ca`, checked over TLS.
async fn setup(args: &RenderArgs, progress: &indicatif::ProgressBar) -> Result<Setup, RenderError> {
    let read = |p: &std::path::PathBuf| {
        std::fs::read(p).map_err(|e| RenderError::from(FileError::new(p, "cannot read", e)))
    };
    let remote = Credentials {
        token: Token::new(args.cluster.token.as_deref())?,
        tls: match &args.cluster.tls_ca {
            Some(ca) => Some(connect::client_tls(
                &read(ca)?,
                args.cluster.tls_domain.as_deref(),
            )),
            None => None,
        },
    };
    let joined = match args.cluster.listen {
        None => None,
        Some(addr) => {
            let Some(secret) = &args.cluster.token else {
                return Err(RenderError::Usage(
                    "--listen needs --token (or SPPM_TOKEN), so that only your workers can join"
                        .into(),
                ));
            };
            let identity = match (&args.cluster.tls_cert, &args.cluster.tls_key) {
                (Some(c), Some(k)) => {
                    Some(tonic::transport::Identity::from_pem(read(c)?, read(k)?))
                }
                _ => None,
            };
            let listen_error = |message: String| RenderError::Listen {
                addr: addr.to_string(),
                message,
            };
            let listener = tokio::net::TcpListener::bind(addr)
                .await
                .map_err(|e| listen_error(e.to_string()))?;
            let bound = listener
                .local_addr()
                .map_err(|e| listen_error(e.to_string()))?;
            let joined = join::serve(listener, secret, remote.clone(), identity)
                .await
                .map_err(|e| RenderError::Usage(format!("--tls-cert/--tls-key: {e}")))?;
            progress.suspend(|| eprintln!("sppm: listening for workers on {bound}"));
            Some(joined)
        }
    };
    let local = args.cluster.connect.is_empty().then(|| {
        // One worker with every core by default: it traces the camera pass
        // once, where one worker per core would each trace all of it, and
        // with two calls out it stays busy (measured: 0.207-0.223 M
        // photons/s at 512 x 512 on 2 cores, against 0.199-0.214 for two
        // one-thread workers).
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as u32;
        let n = args.cluster.workers.unwrap_or(1);
        let threads = (cores / n.max(1)).max(1);
        let secret = args.cluster.token.clone().unwrap_or_else(Token::random);
        (n, threads, secret)
    });
    Ok(Setup {
        replay: None,
        local,
        connect: args.cluster.connect.clone(),
        remote,
        joined,
        deadline: Deadline {
            fixed: args
                .cluster
                .deadline
                .map(std::time::Duration::from_secs_f64),
            ..Default::default()
        },
    })
}

/// The flags that only some integrators take, and the image's size when
/// both sides are given (before any worker starts).
fn check_flags(args: &RenderArgs) -> Result<(), RenderError> {
    if let (Some(w), Some(h)) = (args.camera.width, args.camera.height) {
        settings::check_pixels(w, h)?;
    }
    let tiled = matches!(args.integrator, Integrator::Pt | Integrator::Pm);
    if tiled && (args.metrics.is_some() || args.status.is_some()) {
        return Err(RenderError::Usage(
            "--metrics and --status are for --integrator sppm and ppm (their iterations and photons)".into(),
        ));
    }
    if let Some(addr) = args.status
        && !addr.ip().is_loopback()
        && args.cluster.token.is_none()
    {
        return Err(RenderError::Usage(format!(
            "--status {addr} would show the render to anyone who reaches it: give --token (or SPPM_TOKEN), which every request must then present, or a loopback address"
        )));
    }
    if tiled && (args.progressive.checkpoint.is_some() || args.progressive.resume.is_some()) {
        return Err(RenderError::Usage(
            "--checkpoint and --resume are for --integrator sppm and ppm".into(),
        ));
    }
    if tiled && args.progressive.max_photon_depth.is_some() {
        return Err(RenderError::Usage(
            "--max-photon-depth is for --integrator sppm and ppm; pm's photons end at --max-depth"
                .into(),
        ));
    }
    if tiled && !args.camera.shutter.is_empty() {
        return Err(RenderError::Usage(
            "--shutter: motion blur is rendered by --integrator sppm and ppm (one shutter time per iteration); pt and pm render one time".into(),
        ));
    }
    crate::cli::applies::check(args.integrator, &args.given).map_err(RenderError::Usage)?;
    if args.given.iter().any(|g| g == "chain_photons")
        && !matches!(
            args.progressive.photon_sampler,
            crate::cli::PhotonSamplerArg::Adaptive | crate::cli::PhotonSamplerArg::Auto
        )
    {
        return Err(RenderError::Usage(
            "--chain-photons is for --photon-sampler adaptive and auto: the other samplers have no chains"
                .into(),
        ));
    }
    if args.progressive.kernel == crate::cli::KernelArg::Disk
        && args.progressive.target_error.is_some()
    {
        return Err(RenderError::Usage(
            "--target-error needs --kernel smooth: the disk kernel gives no bias estimate".into(),
        ));
    }
    Ok(())
}

/// What one integrator's render gives back.
struct Rendered {
    img: Image,
    samples: u64,
    iterations: u64,
    interrupted: bool,
    notes: Vec<String>,
    /// Files to write beside the image.
    beside: Vec<(std::path::PathBuf, output::Written)>,
}

/// Renders as `args` says and writes the EXR and PNG.
pub async fn render(
    args: &RenderArgs,
    progress: &indicatif::ProgressBar,
) -> Result<Summary, RenderError> {
    let start = Instant::now();
    let bundle = pb::SceneBundle::from_path(&args.scene)?;
    paths::check(
        &paths::outputs(args),
        &paths::inputs(args, &bundle.paths(&args.scene)),
    )?;
    if let Some(parent) = args.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .map_err(|e| FileError::new(parent, "cannot create the output folder", e))?;
    }
    check_flags(args)?;
    let live = live_views(args, progress).await?;
    let setup = setup(args, progress).await?;
    let waiting = || progress.suspend(|| eprintln!("sppm: waiting for a worker to join"));
    let (mut cluster, info) = Cluster::start(setup, bundle, waiting).await?;
    let (width, height) =
        settings::resolution(args.camera.width, args.camera.height, info.aspect_ratio);
    settings::check_pixels(width, height)?;
    for w in &info.warnings {
        progress.suspend(|| eprintln!("warning: {}: {w}", args.scene.display()));
    }
    if args.integrator == Integrator::Pt && !info.pt_blind_spot.is_empty() {
        let w = &info.pt_blind_spot;
        progress.suspend(|| eprintln!("warning: {}: {w}", args.scene.display()));
    }
    aovs::write(args, &mut cluster, (width, height)).await?;
    let r = match args.integrator {
        Integrator::Pm | Integrator::Pt => {
            tiled::render(args, &mut cluster, &info, (width, height), progress).await?
        }
        Integrator::Sppm | Integrator::Ppm => {
            let s = settings::progressive(args, width, height, &info)?;
            progressive(args, &mut cluster, &s, progress, live.clone()).await?
        }
    };
    progress.finish_and_clear();
    cluster.stop_listening().await;
    if let Some(l) = &live {
        l.update(|l| l.finished = true);
    }

    // The image and the files beside it (the error estimate's), at once.
    let mut files = output::image_files(&args.out, r.img);
    files.extend(r.beside);
    output::write_all(files)?;
    Ok(Summary {
        width,
        height,
        seconds: start.elapsed().as_secs_f64(),
        samples: r.samples,
        iterations: r.iterations,
        workers: cluster.stats(),
        warnings: info.warnings,
        interrupted: r.interrupted,
        notes: r.notes,
    })
}
