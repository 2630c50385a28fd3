//! `sppm render`: the progress bar, the render, and the summary (one line,
//! then a line per worker).

use super::say;
use crate::cli::{Integrator, RenderArgs};

/// The bar as a line on standard error every `every` seconds: indicatif
/// draws nothing where standard error is not a terminal, so the log of a
/// long render (a pod's, a CI job's) showed nothing until the end.
async fn progress_lines(bar: indicatif::ProgressBar, every: f64) {
    let start = std::time::Instant::now();
    let mut tick = tokio::time::interval(std::time::Duration::from_secs_f64(every));
    tick.tick().await;
    loop {
        tick.tick().await;
        let of = bar.length().map_or(String::new(), |l| format!(" of {l}"));
        let msg = bar.message();
        let msg = if msg.is_empty() {
            msg
        } else {
            format!(", {msg}")
        };
        eprintln!(
            "sppm: progress: {}{of}{msg} after {:.0} s",
            bar.position(),
            start.elapsed().as_secs_f64()
        );
    }
}

/// Exit codes: 0 done, 1 failed, 130 interrupted (Ctrl-C or SIGTERM).
pub async fn run(args: &RenderArgs) -> i32 {
    let bar = if args.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let bar = indicatif::ProgressBar::new(0);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{spinner} [{elapsed_precise}] {wide_bar} {human_pos}/{human_len} {msg} ETA {eta}",
            )
            .expect("progress template"),
        );
        bar
    };
    let lines = (!args.quiet && !std::io::IsTerminal::is_terminal(&std::io::stderr()))
        .then(|| tokio::spawn(progress_lines(bar.clone(), args.progress_every)));
    let done = crate::render::render(args, &bar).await;
    if let Some(l) = lines {
        l.abort();
    }
    let s = match done {
        Ok(s) => s,
        Err(e) => {
            bar.finish_and_clear();
            eprintln!("error: {e}");
            return 1;
        }
    };
    let tiled = matches!(args.integrator, Integrator::Pt | Integrator::Pm);
    let failures: u64 = s.workers.iter().map(|w| w.failures).sum();
    let name = format!("{:?}", args.integrator).to_lowercase();
    let what = if tiled {
        let pixels = (s.width as u64 * s.height as u64).max(1);
        format!("{name}, {} spp", s.samples / pixels)
    } else {
        format!("{name}, {} iterations", s.iterations)
    };
    let unit = if tiled { "samples" } else { "photons" };
    for n in &s.notes {
        say(format_args!("sppm: {n}"));
    }
    say(format_args!(
        "sppm: wrote {} ({}x{}, {what}) in {:.2} s: {:.3} M {unit}/s on {} worker{}{}",
        args.out.display(),
        s.width,
        s.height,
        s.seconds,
        s.samples as f64 / s.seconds / 1e6,
        s.workers.len(),
        if s.workers.len() == 1 { "" } else { "s" },
        if failures > 0 {
            format!(", {failures} worker failures")
        } else {
            String::new()
        }
    ));
    if s.interrupted {
        match &args.progressive.checkpoint {
            Some(c) => say(format_args!(
                "sppm: interrupted after {} iterations; continue with --resume {}",
                s.iterations,
                c.display()
            )),
            None => say(format_args!(
                "sppm: interrupted after {} iterations (no --checkpoint)",
                s.iterations
            )),
        }
    }
    for w in &s.workers {
        let rate = if w.seconds > 0.0 {
            format!(
                "{:.3} M {unit}/s of its own time",
                w.samples as f64 / w.seconds / 1e6
            )
        } else {
            format!("no {unit} timed")
        };
        say(format_args!(
            "  worker {}: {} jobs, {rate}, {} failed, {} late, {} dropped, {} backups",
            w.addr, w.jobs, w.failures, w.late, w.dropped, w.backups
        ));
    }
    if !tiled && !s.workers.is_empty() {
        // As the metrics say: the first job of each worker's iteration
        // rides on the camera pass, whose reply comes before it is traced.
        say(format_args!(
            "  (jobs and their photons/s: the queued photon jobs; each worker's first job of an iteration goes out with the camera pass, is not timed apart, and is not counted here)"
        ));
    }
    if s.interrupted { 130 } else { 0 }
}
