//! `sppm`: the coordinator's command line.

use clap::Parser;
use std::io::Write;

/// `println!` that does not panic when stdout is closed (`sppm ... | head`).
macro_rules! say {
    ($($t:tt)*) => {{
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}
use sppm_coordinator::cli::{Cli, Command, Integrator};

fn main() {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .expect("tokio runtime");
    let code = runtime.block_on(async {
        match cli.command {
            Command::Compare { image, reference, exclude_above } => {
                use sppm_coordinator::compare::{compare_masked, mask_above, read_exr};
                let keep = |r: &sppm_coordinator::output::Image| match exclude_above {
                    Some(v) => mask_above(r, v),
                    None => vec![true; r.width as usize * r.height as usize],
                };
                match read_exr(&image).and_then(|a| read_exr(&reference).and_then(|b| compare_masked(&a, &b, &keep(&b)))) {
                    Ok(c) => {
                        say!(
                            "rmse {:.6} relative {:.5} block8 {:.6} relative {:.5} means {:.6} {:.6} {:.6} reference {:.6} {:.6} {:.6}",
                            c.rmse,
                            c.relative_rmse,
                            c.block_rmse,
                            c.relative_block_rmse,
                            c.means[0],
                            c.means[1],
                            c.means[2],
                            c.reference_means[0],
                            c.reference_means[1],
                            c.reference_means[2]
                        );
                        0
                    }
                    Err(e) => {
                        eprintln!("error: {e}");
                        1
                    }
                }
            }
            Command::Average { images, out } => {
                use sppm_coordinator::compare::{average, read_exr, variance_of_mean};
                use sppm_coordinator::render::write_outputs;
                let read: Result<Vec<_>, String> = images.iter().map(|p| read_exr(p)).collect();
                // With two passes or more, their spread: the mean's noise, beside it.
                let variance = out.with_file_name(format!(
                    "{}.variance.exr",
                    out.file_stem().unwrap_or_default().to_string_lossy()
                ));
                let written = read.and_then(|v| {
                    if let Some(dir) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
                        std::fs::create_dir_all(dir)
                            .map_err(|e| format!("{}: cannot create: {e}", dir.display()))?;
                    }
                    write_outputs(&out, &average(&v)?).map_err(|e| e.to_string())?;
                    if v.len() >= 2 {
                        sppm_coordinator::output::write_exr(&variance, &variance_of_mean(&v)?)
                            .map_err(|e| e.to_string())?;
                    }
                    Ok(())
                });
                match written {
                    Ok(()) => 0,
                    Err(e) => {
                        eprintln!("error: {e}");
                        1
                    }
                }
            }
            Command::Bench(b) => {
                use sppm_coordinator::{bench, cli::Bench};
                let mut print = |line: String| say!("{line}");
                let r = match &b {
                    Bench::Accuracy(a) => bench::report::accuracy_command(a, &mut print).await,
                    Bench::Scaling(a) => bench::report::scaling_command(a, &mut print).await,
                    Bench::Plot { csv, out, fit_from, title } => {
                        bench::report::plot_command(csv, out, *fit_from, title, &mut print)
                    }
                };
                match r {
                    Ok(()) => 0,
                    Err(e) => {
                        eprintln!("error: {e}");
                        1
                    }
                }
            }
            Command::Render(args) => {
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
                match sppm_coordinator::render::render(&args, &bar).await {
                    Ok(s) => {
                        let failures: u64 = s.workers.iter().map(|w| w.failures).sum();
                        let what = match args.integrator {
                            Integrator::Pt | Integrator::Pm => format!("{:?}, {} spp", args.integrator, s.samples / (s.width as u64 * s.height as u64).max(1)).to_lowercase(),
                            i => format!("{i:?}, {} iterations", s.iterations).to_lowercase(),
                        };
                        let unit = if matches!(args.integrator, Integrator::Pt | Integrator::Pm) { "samples" } else { "photons" };
                        for n in &s.notes {
                            say!("sppm: {n}");
                        }
                        say!(
                            "sppm: wrote {} ({}x{}, {what}) in {:.2} s: {:.3} M {unit}/s on {} workers{}",
                            args.out.display(),
                            s.width,
                            s.height,
                            s.seconds,
                            s.samples as f64 / s.seconds / 1e6,
                            s.workers.len(),
                            if failures > 0 { format!(", {failures} worker failures") } else { String::new() }
                        );
                        if s.interrupted {
                            match &args.checkpoint {
                                Some(c) => say!(
                                    "sppm: interrupted after {} iterations; continue with --resume {}",
                                    s.iterations,
                                    c.display()
                                ),
                                None => say!("sppm: interrupted after {} iterations (no --checkpoint)", s.iterations),
                            }
                        }
                        for w in &s.workers {
                            say!(
                                "  worker {}: {} jobs, {:.3} M {unit}/s of its own time, {} failed, {} late, {} dropped, {} backups",
                                w.addr,
                                w.jobs,
                                w.samples as f64 / w.seconds.max(1e-9) / 1e6,
                                w.failures,
                                w.late,
                                w.dropped,
                                w.backups
                            );
                        }
                        if s.interrupted { 130 } else { 0 }
                    }
                    Err(e) => {
                        bar.finish_and_clear();
                        eprintln!("error: {e}");
                        1
                    }
                }
            }
        }
    });
    // Local workers are killed as the runtime drops; exit after that.
    drop(runtime);
    std::process::exit(code);
}
