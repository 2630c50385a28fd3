//! `sppm render`: from the command line to the image on disk.

use crate::cli::{Integrator, RenderArgs};
use crate::output::{self, Image};
use crate::pool::{self, Credentials, PoolError, Token, WorkerConn};
use crate::schedule::{Deadline, ScheduleError, WorkerStats};
use crate::settings;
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
    Pool(#[from] PoolError),
    #[error(transparent)]
    Schedule(#[from] ScheduleError),
    #[error(transparent)]
    Write(#[from] output::WriteError),
    #[error(transparent)]
    Run(#[from] crate::sppm::run::RunError),
    #[error(transparent)]
    Checkpoint(#[from] crate::checkpoint::CheckpointError),
    #[error(transparent)]
    Pm(#[from] crate::pm::PmError),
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

/// Image size from the command line and the camera's aspect ratio.
pub fn resolution(width: Option<u32>, height: Option<u32>, aspect: f32) -> (u32, u32) {
    let aspect = if aspect.is_finite() && aspect > 0.0 {
        aspect as f64
    } else {
        1.0
    };
    let clamp = |v: f64| (v.round() as u32).clamp(1, 65536);
    match (width, height) {
        (Some(w), Some(h)) => (w, h),
        (Some(w), None) => (w, clamp(w as f64 / aspect)),
        (None, Some(h)) => (clamp(h as f64 * aspect), h),
        (None, None) => (512, clamp(512.0 / aspect)),
    }
}

/// Renders as `args` says and writes the EXR and PNG.
pub async fn render(
    args: &RenderArgs,
    progress: &indicatif::ProgressBar,
) -> Result<Summary, RenderError> {
    let start = Instant::now();
    let bundle = pb::SceneBundle::from_path(&args.scene)?;
    let hash = bundle.content_hash();
    if let Some(parent) = args.out.parent().filter(|p| !p.as_os_str().is_empty())
        && let Err(e) = std::fs::create_dir_all(parent)
    {
        return Err(RenderError::Usage(format!(
            "{}: cannot create the output folder {}: {e}",
            args.out.display(),
            parent.display()
        )));
    }

    // Credentials for workers elsewhere (--connect, joining): the given
    // token, and TLS with --tls-ca.
    let read = |p: &std::path::PathBuf| {
        std::fs::read(p)
            .map_err(|e| RenderError::Usage(format!("{}: cannot read: {e}", p.display())))
    };
    let remote = Credentials {
        token: Token::new(args.token.as_deref())?,
        tls: match &args.tls_ca {
            Some(ca) => Some(pool::client_tls(&read(ca)?, args.tls_domain.as_deref())),
            None => None,
        },
    };
    let joined = match args.listen {
        None => None,
        Some(addr) => {
            let Some(secret) = &args.token else {
                return Err(RenderError::Usage(
                    "--listen needs --token (or SPPM_TOKEN), so that only your workers can join"
                        .into(),
                ));
            };
            let identity = match (&args.tls_cert, &args.tls_key) {
                (Some(c), Some(k)) => {
                    Some(tonic::transport::Identity::from_pem(read(c)?, read(k)?))
                }
                _ => None,
            };
            let listener = tokio::net::TcpListener::bind(addr)
                .await
                .map_err(|e| RenderError::Usage(format!("--listen {addr}: {e}")))?;
            let bound = listener
                .local_addr()
                .map_err(|e| RenderError::Usage(e.to_string()))?;
            let joined = crate::pool::join::serve(listener, secret, remote.clone(), identity)
                .map_err(|e| RenderError::Usage(format!("--tls-cert/--tls-key: {e}")))?;
            progress.suspend(|| eprintln!("sppm: listening for workers on {bound}"));
            Some(joined)
        }
    };
    let deadline = Deadline {
        fixed: args.deadline.map(std::time::Duration::from_secs_f64),
        ..Default::default()
    };
    // Workers: spawned here, on loopback, with a token of their own unless
    // one is given; or running elsewhere.
    let (_local, addrs, creds) = if args.connect.is_empty() {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as u32;
        let n = args.workers.unwrap_or(cores);
        let threads = (cores / n.max(1)).max(1);
        let secret = args.token.clone().unwrap_or_else(Token::random);
        let (local, addrs) = pool::spawn_local(n, threads, &secret).await?;
        let creds = Credentials {
            token: Token::new(Some(&secret))?,
            tls: None,
        };
        (Some(local), addrs, creds)
    } else {
        (None, args.connect.clone(), remote.clone())
    };
    let mut workers: Vec<WorkerConn> = Vec::new();
    for a in &addrs {
        workers.push(pool::connect(a, &creds).await?);
    }
    if workers.is_empty()
        && let Some(j) = &joined
    {
        // A coordinator started with --workers 0: wait for the first to join.
        progress.suspend(|| eprintln!("sppm: waiting for a worker to join"));
        j.wait().await;
        workers = j.take();
    }
    let mut info = None;
    for w in &mut workers {
        let i = pool::load_scene(w, &bundle, &hash).await?;
        info.get_or_insert(i);
    }
    let Some(info) = info else {
        return Err(RenderError::Usage(
            "no workers: give --workers N, --connect or --listen".into(),
        ));
    };
    let (width, height) = resolution(args.width, args.height, info.aspect_ratio);

    let tiled = matches!(args.integrator, Integrator::Pt | Integrator::Pm);
    if tiled && (args.checkpoint.is_some() || args.resume.is_some()) {
        return Err(RenderError::Usage(
            "--checkpoint and --resume are for --integrator sppm and ppm".into(),
        ));
    }
    if tiled && !args.shutter.is_empty() {
        return Err(RenderError::Usage(
            "--shutter: motion blur is rendered by --integrator sppm and ppm (one shutter time per iteration); pt and pm render one time".into(),
        ));
    }
    for w in &info.warnings {
        progress.suspend(|| eprintln!("warning: {}: {w}", args.scene.display()));
    }
    let mut interrupted = false;
    let mut notes = Vec::new();
    let (img, samples, iterations, workers) = match args.integrator {
        Integrator::Pm => {
            let run = settings::pm_run(args, &hash, width, height, &info, deadline);
            let spp = run.template.spp;
            let total = width as u64 * height as u64 * spp as u64;
            progress.set_length(total);
            let bar = progress.clone();
            let (img, stats, report, pm_notes) =
                crate::pm::render(workers, &run, std::sync::Arc::new(move |n| bar.inc(n))).await?;
            notes = pm_notes;
            notes.push(report.describe());
            (img, total, 1, stats)
        }
        Integrator::Pt => {
            let template = settings::pt_request(args, &hash, width, height);
            let total = width as u64 * height as u64 * args.spp.unwrap_or(64) as u64;
            progress.set_length(total);
            let bar = progress.clone();
            let (img, stats) = tiles::render(
                &workers,
                template,
                args.tile_size,
                std::sync::Arc::new(move |n| bar.inc(n)),
                deadline,
            )
            .await?;
            (img, total, 1, stats.into_iter().map(|(s, _)| s).collect())
        }
        Integrator::Sppm | Integrator::Ppm => {
            let s = settings::progressive(args, width, height, &info, deadline)?;
            if s.disk_kernel && args.target_error.is_some() {
                return Err(RenderError::Usage(
                    "--target-error needs --kernel smooth: the disk kernel gives no bias estimate"
                        .into(),
                ));
            }
            progress.set_length(s.iterations);
            let identity = crate::checkpoint::Identity::of(hash, &s);
            let regions = match &args.resume {
                Some(path) => crate::checkpoint::load(path, &identity, s.alpha)?,
                None => crate::sppm::Regions::new(s.width, s.height, s.initial_radius, s.alpha),
            };
            let persist = Persistence {
                joined,
                scene: (std::sync::Arc::new(bundle.clone()), hash),
                checkpoint: args.checkpoint.clone().map(|p| (p, args.checkpoint_every)),
                identity,
                stop: stop_on_signal(),
            };
            let photons_at_start = regions.photons;
            let mut write_error = None;
            let mut stopped_at = None;
            let (regions, stats, stopped) = crate::sppm::run::run(
                workers,
                hash,
                &s,
                regions,
                &persist,
                |r, elapsed, live, _| {
                    progress.set_position(r.iterations);
                    let mut msg = format!(
                        "iterations, {:.2} M photons/s, {live} workers",
                        (r.photons - photons_at_start) as f64
                            / elapsed.as_secs_f64().max(1e-9)
                            / 1e6
                    );
                    // The error target: the share of pixels under it.
                    let mut reached = false;
                    if let Some(target) = args.target_error
                        && r.iterations >= 2
                    {
                        let img = r.image();
                        let e =
                            error::images(r.width, r.height, &r.err, r.iterations, args.confidence);
                        let (share, median) =
                            error::coverage(&img, &e.bound, target, args.error_floor);
                        msg += &format!(
                            ", error {:.2}% (median), {:.1}% of pixels under {:.2}%",
                            median * 100.0,
                            share * 100.0,
                            target * 100.0
                        );
                        reached = share >= args.target_coverage;
                        stopped_at = reached.then_some((share, median));
                    }
                    progress.set_message(msg);
                    if snapshot_due(r.iterations, args.snapshot_every)
                        && let Err(e) = write_outputs(&args.out, &r.image())
                    {
                        write_error.get_or_insert(e);
                    }
                    reached
                },
            )
            .await?;
            if let Some((share, median)) = stopped_at {
                notes.push(format!(
                    "stopped at the error target after {} iterations: {:.1}% of pixels under {:.2}% (median bound {:.2}%) at confidence {}",
                    regions.iterations,
                    share * 100.0,
                    args.target_error.unwrap_or_default() * 100.0,
                    median * 100.0,
                    args.confidence
                ));
            }
            if !s.disk_kernel {
                write_error_outputs(&args.out, &regions, args.confidence, args.error_floor)?;
            }
            interrupted = stopped;
            if let Some(e) = write_error {
                return Err(e.into());
            }
            (
                regions.image(),
                regions.photons - photons_at_start,
                regions.iterations,
                stats,
            )
        }
    };
    progress.finish_and_clear();

    write_outputs(&args.out, &img)?;
    Ok(Summary {
        width,
        height,
        seconds: start.elapsed().as_secs_f64(),
        samples,
        iterations,
        workers,
        warnings: info.warnings,
        interrupted,
        notes,
    })
}

pub fn write_outputs(out: &std::path::Path, img: &Image) -> Result<(), output::WriteError> {
    output::write_exr(out, img)?;
    output::write_png(&output::preview_path(out), img)
}

/// The error estimate beside `out`: `<stem>.error.exr` (the bound, RGB),
/// `<stem>.bias-noise.exr` (|bias| / noise), `<stem>.bias.exr` (signed),
/// `<stem>.noise.exr` (t times the standard error), and false-colour PNGs
/// of the first two.
pub fn write_error_outputs(
    out: &std::path::Path,
    r: &crate::sppm::Regions,
    confidence: f64,
    floor: f64,
) -> Result<(), output::WriteError> {
    let e = error::images(r.width, r.height, &r.err, r.iterations, confidence);
    let beside = |suffix: &str| {
        let stem = out
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        out.with_file_name(format!("{stem}.{suffix}"))
    };
    output::write_exr(&beside("error.exr"), &e.bound)?;
    output::write_exr(&beside("bias-noise.exr"), &e.ratio)?;
    output::write_exr(&beside("bias.exr"), &e.bias)?;
    output::write_exr(&beside("noise.exr"), &e.noise)?;
    let img = r.image();
    output::write_png_linear(
        &beside("error.png"),
        &error::false_colour_error(&img, &e.bound, floor),
    )?;
    output::write_png_linear(
        &beside("bias-noise.png"),
        &error::false_colour_ratio(&e.ratio),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_resolution_follows_the_aspect_ratio() {
        assert_eq!(resolution(None, None, 1.0), (512, 512));
        assert_eq!(resolution(None, None, 2.0), (512, 256));
        assert_eq!(resolution(Some(300), None, 1.5), (300, 200));
        assert_eq!(resolution(None, Some(100), 1.5), (150, 100));
        assert_eq!(resolution(Some(7), Some(9), 1.5), (7, 9));
        assert_eq!(resolution(None, None, f32::NAN), (512, 512));
    }
}
