//! `sppm render` of SPPM and PPM: the iteration loop's callbacks (the
//! progress line, the error target, snapshots: docs/design.md, step 5),
//! the live views the render feeds, and the image's files with the error
//! estimate's beside it.

use super::{RenderError, Rendered, stop_on_signal};
use crate::cli::RenderArgs;
use crate::cluster::Cluster;
use crate::output::{self, Image};
use crate::settings;
use crate::sppm::error;
use crate::sppm::run::{Persistence, snapshot_due};
use std::time::Instant;

/// `--metrics ADDR` and `--status ADDR`: binds each, says where (the port
/// may be 0), and serves the render's one [`crate::live::Live`] state
/// there; `None` when neither is asked for.
pub(super) async fn live_views(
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
pub(super) async fn progressive(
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
    let regions = first_regions(args, s, &identity, progress)?;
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
    if let Some(l) = &shown_to {
        l.update(|l| {
            l.iterations_at_start = regions.iterations;
            l.target_error = args.progressive.target_error;
            l.time_limit = s.time_limit.map(|t| t.as_secs_f64());
        });
    }
    let photons_at_start = regions.photons;
    let mut after = AfterIteration {
        args,
        s,
        progress,
        shown_to: shown_to.as_ref(),
        photons_at_start,
        estimated: None,
        median: None,
        lines: !args.quiet && !std::io::IsTerminal::is_terminal(&std::io::stderr()),
        published: None,
        stopped_at: None,
        write_error: None,
        snapshots: output::Background::default(),
    };
    let (regions, interrupted) =
        crate::sppm::run::run(cluster, s, regions, &persist, |r, elapsed, live, _| {
            after.call(r, elapsed, live)
        })
        .await?;
    if let Err(e) = after.snapshots.finish() {
        after.write_error.get_or_insert(e);
    }
    let mut notes = Vec::new();
    if let Some((share, median)) = after.stopped_at {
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
    if let Some(e) = after.write_error {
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

/// The statistics a render starts from: the checkpoint it resumes, or
/// every region at its first radius.
fn first_regions(
    args: &RenderArgs,
    s: &settings::ProgressiveSettings,
    identity: &crate::sppm::checkpoint::Identity,
    progress: &indicatif::ProgressBar,
) -> Result<crate::sppm::Regions, RenderError> {
    Ok(match &args.progressive.resume_from() {
        Some(path) => {
            let r = crate::sppm::checkpoint::load(path, identity, s.alpha)?
                .with_schedule(s.radius_steps, s.iteration.eye_points);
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
        None => s.fresh_regions(),
    })
}

/// What the render does after each merge (docs/design.md, step 5): the
/// progress line, the error target, the live views, the snapshots.
struct AfterIteration<'a> {
    args: &'a RenderArgs,
    s: &'a settings::ProgressiveSettings,
    progress: &'a indicatif::ProgressBar,
    shown_to: Option<&'a crate::live::Live>,
    photons_at_start: u64,
    /// Without a target, the shown error estimate is made at most once a
    /// second (it costs a pass over the image).
    estimated: Option<Instant>,
    /// The error estimate's median when last made, shown in the progress
    /// line until the next.
    median: Option<f64>,
    /// Progress comes as lines (standard error is not a terminal): a
    /// program that reads them (Blender's add-on) shows the error
    /// estimate, so it is made as for the status page.
    lines: bool,
    /// The status page's image: at each snapshot, and at least every 10 s.
    published: Option<Instant>,
    /// The error target's share of pixels and median when it was reached.
    stopped_at: Option<(f64, f64)>,
    write_error: Option<output::WriteError>,
    snapshots: output::Background,
}

impl AfterIteration<'_> {
    /// After the merge of `r`'s last iteration: whether the error target
    /// is reached (the render then ends).
    fn call(
        &mut self,
        r: &crate::sppm::Regions,
        elapsed: std::time::Duration,
        live: usize,
    ) -> bool {
        let (args, s) = (self.args, self.s);
        self.progress.set_position(r.iterations);
        let mut msg = format!(
            "iterations, {:.2} M photons/s, {live} worker{}",
            (r.photons - self.photons_at_start) as f64 / elapsed.as_secs_f64().max(1e-9) / 1e6,
            if live == 1 { "" } else { "s" }
        );
        // The image and the error estimate, each made at most once an
        // iteration, for the target, the status page and the snapshot.
        let mut img: Option<Image> = None;
        let mut estimate: Option<error::ErrorImages> = None;
        // The error target: the share of pixels under it.
        let mut reached = false;
        let target = args.progressive.target_error;
        let shown = (self.shown_to.is_some() || self.lines)
            && !s.disk_kernel()
            && self
                .estimated
                .is_none_or(|t| t.elapsed().as_secs_f64() >= 1.0);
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
                self.stopped_at = reached.then_some((share, median));
            }
            self.median = Some(median);
            if let Some(l) = self.shown_to {
                l.update(|l| {
                    l.error_median = Some(median);
                    l.error_coverage = target.map(|_| share);
                    l.add_to_curve(elapsed.as_secs_f64(), median);
                });
            }
            self.estimated = Some(Instant::now());
        }
        if target.is_none()
            && let Some(m) = self.median
        {
            msg += &format!(", error {:.2}% (median)", m * 100.0);
        }
        self.progress.set_message(msg);
        // The last iteration's image is written once, after the loop.
        let last = reached || r.iterations == s.iterations;
        let due = snapshot_due(r.iterations, args.progressive.snapshot_every);
        if let Some(l) = self.shown_to
            && (due
                || self
                    .published
                    .is_none_or(|t| t.elapsed().as_secs_f64() >= 10.0))
        {
            let img = img.get_or_insert_with(|| r.image());
            publish(l, (r, img, estimate.as_ref()), args, s.disk_kernel());
            self.published = Some(Instant::now());
        }
        if due
            && !last
            && let Err(e) = self.snapshots.write(output::image_files(
                &args.out,
                img.unwrap_or_else(|| r.image()),
            ))
        {
            self.write_error.get_or_insert(e);
        }
        reached
    }
}

pub fn write_outputs(out: &std::path::Path, img: Image) -> Result<(), output::WriteError> {
    output::write_all(output::image_files(out, img))
}

/// The error estimate beside `out`: `<stem>.error.exr` (the bound, RGB),
/// `<stem>.bias-noise.exr` (|bias| / noise), `<stem>.bias.exr` (signed),
/// `<stem>.noise.exr` (t times the standard error), `<stem>.se.exr` (the
/// standard error), and false-colour PNGs
/// of the first two; `img` is `r`'s image.
pub fn error_files(
    out: &std::path::Path,
    r: &crate::sppm::Regions,
    img: &Image,
    confidence: f64,
    floor: f64,
) -> Vec<(std::path::PathBuf, output::Written)> {
    let e = error::of_regions(r, confidence);
    let error_png = error::false_colour_error(img, &e.bound, floor);
    let ratio_png = error::false_colour_ratio(&e.ratio);
    use output::Written::{Exr, PngLinear};
    use std::sync::Arc;
    let written = [
        Exr(Arc::new(e.bound)),
        Exr(Arc::new(e.ratio)),
        Exr(Arc::new(e.bias)),
        Exr(Arc::new(e.noise)),
        Exr(Arc::new(e.se)),
        PngLinear(Arc::new(error_png)),
        PngLinear(Arc::new(ratio_png)),
    ];
    error_file_names(out).into_iter().zip(written).collect()
}

/// The names of [`error_files`], in its order.
pub fn error_file_names(out: &std::path::Path) -> Vec<std::path::PathBuf> {
    let stem = out
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    [
        "error.exr",
        "bias-noise.exr",
        "bias.exr",
        "noise.exr",
        "se.exr",
        "error.png",
        "bias-noise.png",
    ]
    .iter()
    .map(|suffix| out.with_file_name(format!("{stem}.{suffix}")))
    .collect()
}
