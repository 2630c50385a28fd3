//! `sppm render`: from the command line to the image on disk.

use crate::cli::{Integrator, RenderArgs};
use crate::cluster::{
    Cluster, ClusterError, ConnectError, Credentials, Deadline, Setup, Token, WorkerStats, connect,
    join,
};
use crate::output::{self, FileError, Image};
use crate::settings::{self, SettingsError};
use crate::sppm::error;
use crate::sppm::run::{Persistence, snapshot_due};
use crate::tiles;
use sppm_proto::bundle::BundleError;
use sppm_proto::pb;
use std::time::Instant;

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
    let bar = progress.clone();
    let tick = std::sync::Arc::new(move |n| bar.inc(n));
    let hash = cluster.scene_hash();
    let r = match args.integrator {
        Integrator::Pm => {
            let run = settings::pm_run(args, &hash, width, height, &info);
            let total = width as u64 * height as u64 * run.template.spp as u64;
            progress.set_length(total);
            let (img, report, mut notes) = crate::pm::render(&mut cluster, &run, tick).await?;
            notes.push(report.describe());
            Rendered {
                img,
                samples: total,
                iterations: 1,
                interrupted: false,
                notes,
                beside: Vec::new(),
            }
        }
        Integrator::Pt => {
            let template = settings::pt_request(args, &hash, width, height);
            let total = width as u64 * height as u64 * template.spp as u64;
            progress.set_length(total);
            let img = tiles::render(
                &mut cluster,
                template,
                args.tiled.tile_size,
                tiles::Takers::Newcomers,
                tick,
            )
            .await?;
            Rendered {
                img,
                samples: total,
                iterations: 1,
                interrupted: false,
                notes: Vec::new(),
                beside: Vec::new(),
            }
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

/// `--metrics ADDR` and `--status ADDR`: binds each, says where (the port
/// may be 0), and serves the render's one [`crate::live::Live`] state
/// there; `None` when neither is asked for.
async fn live_views(
    args: &RenderArgs,
    progress: &indicatif::ProgressBar,
) -> Result<Option<crate::live::Live>, RenderError> {
    if args.metrics.is_none() && args.status.is_none() {
        return Ok(None);
    }
    let name = format!("{:?}", args.integrator).to_lowercase();
    let live = crate::live::Live::new(&name, 0, 0);
    let bind = |flag: &'static str, addr: std::net::SocketAddr| async move {
        let failed = |e: std::io::Error| RenderError::Serve {
            flag,
            addr: addr.to_string(),
            message: e.to_string(),
        };
        let listener = tokio::net::TcpListener::bind(addr).await.map_err(failed)?;
        let bound = listener.local_addr().map_err(failed)?;
        Ok::<_, RenderError>((listener, bound))
    };
    if let Some(addr) = args.metrics {
        let (listener, bound) = bind("--metrics", addr).await?;
        crate::live::metrics::serve(listener, live.clone());
        progress.suspend(|| eprintln!("sppm: metrics on http://{bound}/metrics"));
    }
    if let Some(addr) = args.status {
        let (listener, bound) = bind("--status", addr).await?;
        let token = (!addr.ip().is_loopback())
            .then(|| args.cluster.token.clone())
            .flatten();
        crate::live::status::serve(listener, live.clone(), token);
        progress.suspend(|| eprintln!("sppm: status page on http://{bound}/"));
    }
    Ok(Some(live))
}

/// Publishes `r`'s image and error map to the status page (the next
/// snapshot).
/// `img` is `r`'s image, and `estimate` its error estimate when one was
/// made for this iteration already (else one is made here).
fn publish(
    live: &crate::live::Live,
    (r, img, estimate): (&crate::sppm::Regions, &Image, Option<&error::ErrorImages>),
    args: &RenderArgs,
    disk: bool,
) {
    let image = bytes::Bytes::from(output::png_bytes(img, true));
    let error = (!disk && r.iterations >= 2).then(|| {
        let made;
        let e = match estimate {
            Some(e) => e,
            None => {
                made = error::of_regions(r, args.progressive.confidence);
                &made
            }
        };
        let map = error::false_colour_error(img, &e.bound, args.progressive.error_floor);
        bytes::Bytes::from(output::png_bytes(&map, false))
    });
    live.update(|l| {
        l.snapshot += 1;
        l.image_png = Some(image);
        if error.is_some() {
            l.error_png = error;
        }
    });
}

/// SPPM or PPM: fresh or resumed statistics, the progress line, the error
/// target, snapshots and checkpoints, and the state shown to `live`.
async fn progressive(
    args: &RenderArgs,
    cluster: &mut Cluster,
    s: &settings::ProgressiveSettings,
    progress: &indicatif::ProgressBar,
    shown_to: Option<crate::live::Live>,
) -> Result<Rendered, RenderError> {
    match s.iterations {
        // Until the time limit or the error target: no length to show.
        u64::MAX => progress.unset_length(),
        n => progress.set_length(n),
    }
    let identity = crate::sppm::checkpoint::Identity::of(cluster.scene_hash(), s);
    let regions = match &args.progressive.resume_from() {
        Some(path) => {
            let r = crate::sppm::checkpoint::load(path, &identity, s.alpha)?;
            progress.suspend(|| {
                eprintln!(
                    "sppm: resuming {} at iteration {} of {}",
                    path.display(),
                    r.iterations,
                    s.iterations
                )
            });
            r
        }
        None => crate::sppm::Regions::new(
            s.iteration.width,
            s.iteration.height,
            s.first_radius(),
            s.alpha,
        )
        .with_strata(s.strata),
    };
    let persist = Persistence {
        checkpoint: args
            .progressive
            .checkpoint
            .clone()
            .map(|p| (p, args.progressive.checkpoint_every)),
        identity,
        stop: stop_on_signal(),
        live: shown_to.clone(),
    };
    // Without a target, the shown error estimate is made at most once a
    // second (it costs a pass over the image).
    let mut estimated: Option<Instant> = None;
    // The status page's image: at each snapshot, and at least every 10 s.
    let mut published: Option<Instant> = None;
    if let Some(l) = &shown_to {
        l.update(|l| {
            l.iterations_at_start = regions.iterations;
            l.target_error = args.progressive.target_error;
            l.time_limit = s.time_limit.map(|t| t.as_secs_f64());
        });
    }
    let photons_at_start = regions.photons;
    let mut write_error = None;
    let mut snapshots = output::Background::default();
    let mut stopped_at = None;
    let (regions, interrupted) =
        crate::sppm::run::run(cluster, s, regions, &persist, |r, elapsed, live, _| {
            progress.set_position(r.iterations);
            let mut msg = format!(
                "iterations, {:.2} M photons/s, {live} worker{}",
                (r.photons - photons_at_start) as f64 / elapsed.as_secs_f64().max(1e-9) / 1e6,
                if live == 1 { "" } else { "s" }
            );
            // The image and the error estimate, each made at most once an
            // iteration, for the target, the status page and the snapshot.
            let mut img: Option<Image> = None;
            let mut estimate: Option<error::ErrorImages> = None;
            // The error target: the share of pixels under it.
            let mut reached = false;
            let target = args.progressive.target_error;
            let shown = shown_to.is_some()
                && !s.disk_kernel()
                && estimated.is_none_or(|t| t.elapsed().as_secs_f64() >= 1.0);
            if (target.is_some() || shown) && r.iterations >= 2 {
                let img = img.insert(r.image());
                let e = estimate.insert(error::of_regions(r, args.progressive.confidence));
                let (share, median) = error::coverage(
                    img,
                    &e.bound,
                    target.unwrap_or(0.0),
                    args.progressive.error_floor,
                );
                if let Some(target) = target {
                    msg += &format!(
                        ", error {:.2}% (median), {:.1}% of pixels under {:.2}%",
                        median * 100.0,
                        share * 100.0,
                        target * 100.0
                    );
                    reached = share >= args.progressive.target_coverage;
                    stopped_at = reached.then_some((share, median));
                }
                if let Some(l) = &shown_to {
                    l.update(|l| {
                        l.error_median = Some(median);
                        l.error_coverage = target.map(|_| share);
                        l.add_to_curve(elapsed.as_secs_f64(), median);
                    });
                }
                estimated = Some(Instant::now());
            }
            progress.set_message(msg);
            // The last iteration's image is written once, after the loop.
            let last = reached || r.iterations == s.iterations;
            let due = snapshot_due(r.iterations, args.progressive.snapshot_every);
            if let Some(l) = &shown_to
                && (due || published.is_none_or(|t| t.elapsed().as_secs_f64() >= 10.0))
            {
                let img = img.get_or_insert_with(|| r.image());
                publish(l, (r, img, estimate.as_ref()), args, s.disk_kernel());
                published = Some(Instant::now());
            }
            if due
                && !last
                && let Err(e) = snapshots.write(output::image_files(
                    &args.out,
                    img.unwrap_or_else(|| r.image()),
                ))
            {
                write_error.get_or_insert(e);
            }
            reached
        })
        .await?;
    if let Err(e) = snapshots.finish() {
        write_error.get_or_insert(e);
    }
    let mut notes = Vec::new();
    if let Some((share, median)) = stopped_at {
        notes.push(format!(
            "stopped at the error target after {} iterations: {:.1}% of pixels under {:.2}% (median bound {:.2}%) at confidence {}",
            regions.iterations,
            share * 100.0,
            args.progressive.target_error.unwrap_or_default() * 100.0,
            median * 100.0,
            args.progressive.confidence
        ));
    }
    // Written with the image, all at once.
    let img = regions.image();
    if let Some(l) = &shown_to {
        publish(l, (&regions, &img, None), args, s.disk_kernel());
    }
    let beside = if s.disk_kernel() {
        Vec::new()
    } else {
        error_files(
            &args.out,
            &regions,
            &img,
            args.progressive.confidence,
            args.progressive.error_floor,
        )
    };
    if let Some(e) = write_error {
        return Err(e.into());
    }
    Ok(Rendered {
        img,
        samples: regions.photons - photons_at_start,
        iterations: regions.iterations,
        interrupted,
        notes,
        beside,
    })
}

pub fn write_outputs(out: &std::path::Path, img: Image) -> Result<(), output::WriteError> {
    output::write_all(output::image_files(out, img))
}

/// The error estimate beside `out`: `<stem>.error.exr` (the bound, RGB),
/// `<stem>.bias-noise.exr` (|bias| / noise), `<stem>.bias.exr` (signed),
/// `<stem>.noise.exr` (t times the standard error), and false-colour PNGs
/// of the first two; `img` is `r`'s image.
pub fn error_files(
    out: &std::path::Path,
    r: &crate::sppm::Regions,
    img: &Image,
    confidence: f64,
    floor: f64,
) -> Vec<(std::path::PathBuf, output::Written)> {
    let e = error::of_regions(r, confidence);
    let beside = |suffix: &str| {
        let stem = out
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        out.with_file_name(format!("{stem}.{suffix}"))
    };
    let error_png = error::false_colour_error(img, &e.bound, floor);
    let ratio_png = error::false_colour_ratio(&e.ratio);
    use output::Written::{Exr, PngLinear};
    use std::sync::Arc;
    vec![
        (beside("error.exr"), Exr(Arc::new(e.bound))),
        (beside("bias-noise.exr"), Exr(Arc::new(e.ratio))),
        (beside("bias.exr"), Exr(Arc::new(e.bias))),
        (beside("noise.exr"), Exr(Arc::new(e.noise))),
        (beside("error.png"), PngLinear(Arc::new(error_png))),
        (beside("bias-noise.png"), PngLinear(Arc::new(ratio_png))),
    ]
}
