//! The commands: measure (or model), print the table as it grows, write the files.

use super::BenchError;
use super::{accuracy, model, plot, scaling, table, time_to_error};
use crate::output::FileError;

/// `sppm bench accuracy`: the table as it is measured, then the slopes;
/// `accuracy.csv` and `accuracy.png` in `--out`.
pub async fn accuracy_command(
    a: &crate::cli::AccuracyArgs,
    say: &mut dyn FnMut(String),
) -> Result<(), BenchError> {
    let mut compared = Vec::new();
    for p in &a.compare {
        compared.push(table::read_csv(p)?);
    }
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).map_err(|e| FileError::new(dir, "cannot create", e))?;
    }
    say(table::console_header());
    let rows = accuracy::run(a, |r| {
        say(table::console_line(&r.cells(table::Style::Console)))
    })
    .await?;
    let from = a.fit_from.unwrap_or(a.time_limit / 30.0);
    let net = rows.iter().all(|r| r.relative_rmse_net.is_some());
    for (name, slope, n) in accuracy::slopes(&rows, from) {
        say(format!(
            "{name}: slope {} over {n} checkpoints after {from:.2} s",
            slope.map_or("-".into(), |s| format!("{s:.3}"))
        ));
    }
    let lines = lines_of(&[&[rows.clone()][..], &compared].concat(), from);
    if let Some(dir) = &a.out {
        let csv = dir.join("accuracy.csv");
        std::fs::write(&csv, table::to_csv(&rows))
            .map_err(|e| FileError::new(&csv, "cannot write", e))?;
        let png = dir.join("accuracy.png");
        let scene = a.scene.file_stem().unwrap_or_default().to_string_lossy();
        let scene = if scene == "scene" {
            a.scene
                .parent()
                .and_then(|p| p.file_name())
                .map_or(scene.to_string(), |n| n.to_string_lossy().into_owned())
        } else {
            scene.into_owned()
        };
        plot::accuracy(
            &png,
            &format!("{scene}: error against time (slopes fitted after {from:.1} s)"),
            y_label(net),
            &lines,
        )?;
        say(format!(
            "sppm: wrote {} and {}",
            csv.display(),
            png.display()
        ));
    }
    Ok(())
}

/// `sppm bench scaling`: each count measured.
pub async fn scaling_command(
    a: &crate::cli::ScalingArgs,
    say: &mut dyn FnMut(String),
) -> Result<(), BenchError> {
    scaling::render_args(a)?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as u32;
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).map_err(|e| FileError::new(dir, "cannot create", e))?;
    }
    let per = if a.weak || a.replay {
        " per worker"
    } else {
        ""
    };
    say(format!(
        "sppm: {}x{}, {} photons per iteration{per} in batches of {}, {}, {cores} cores here",
        a.width,
        a.height,
        a.photons_per_iteration
            .unwrap_or(a.width as u64 * a.height as u64),
        a.photon_batch.map_or(
            "4 a worker up to 16 workers, 2 from 32 (at least 16384 photons)".to_string(),
            |b| b.to_string()
        ),
        if a.replay {
            "replay workers (a load generator: one real iteration replayed; the image means nothing)"
                .to_string()
        } else if !a.running.connect.is_empty() {
            format!("running workers at {}", a.running.connect.join(","))
        } else {
            format!("{} thread(s) per worker", a.threads)
        }
    ));
    say(format!(
        "{:>8} {:>6} {:>6} {:>8} {:>12} {:>6} {:>11} {:>11} {:>9} {:>7} {:>8} {:>7} {:>8} {:>9} {:>8}",
        "workers",
        "jobs",
        "apart",
        "s/iter",
        "photons/s",
        "eff",
        "sent B/it",
        "recv B/it",
        "merge ms",
        "cam ms",
        "trace ms",
        "take ms",
        "check ms",
        "recv MB/s",
        "cpu ms"
    ));
    let mut measured: Vec<scaling::Measured> = Vec::new();
    for &n in &a.workers {
        let m = scaling::measure(a, n).await?;
        let one = measured
            .iter()
            .chain(std::iter::once(&m))
            .find(|m| m.workers == 1)
            .map(|o| o.photons_per_second());
        say(format!(
            "{:>8} {:>6.0} {:>6.1} {:>8.4} {:>12.0} {:>6} {:>11.0} {:>11.0} {:>9.2} {:>7.1} {:>8.1} {:>7.1} {:>8.1} {:>9.1} {:>8.1}{}",
            n,
            m.batches,
            m.apart,
            m.seconds,
            m.photons_per_second(),
            one.map_or("-".into(), |p| format!(
                "{:.2}",
                m.photons_per_second() / (n as f64 * p)
            )),
            m.sent,
            m.received,
            m.merge * 1e3,
            m.camera_wall * 1e3,
            m.trace_wall * 1e3,
            m.take_wall * 1e3,
            m.check * 1e3,
            m.received_per_second() / 1e6,
            m.cpu * 1e3,
            if !a.replay && a.running.connect.is_empty() && n * a.threads > cores {
                "  (oversubscribed)"
            } else {
                ""
            }
        ));
        measured.push(m);
    }
    if let Some(dir) = &a.out {
        let csv = dir.join("scaling.csv");
        std::fs::write(&csv, scaling::to_csv(&measured))
            .map_err(|e| FileError::new(&csv, "cannot write", e))?;
        say(format!("sppm: wrote {}", csv.display()));
    }
    Ok(())
}

/// `sppm bench time-to-error`: the rule, a line per run as it ends, the
/// target, then a line per run and the speed-up per count over rounds;
/// the CSVs and both plots in `--out`.
pub async fn time_to_error_command(
    a: &crate::cli::TimeToErrorArgs,
    say: &mut dyn FnMut(String),
) -> Result<(), BenchError> {
    let scorer = accuracy::Scorer::open(&a.reference, a.exclude.exclude_above)?;
    let k = a.scale;
    let (w, h) = (scorer.reference.width * k, scorer.reference.height * k);
    time_to_error::render_args(a, w, h, a.seed)?;
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).map_err(|e| FileError::new(dir, "cannot create", e))?;
    }
    say(format!(
        "sppm: time to error, {}x{} (scored at {}x{}: 8 x 8-block relative RMSE{}), {} s a render, \
         photons per iteration {}, {} round(s) of {} worker(s), {}",
        scorer.reference.width * k,
        scorer.reference.height * k,
        scorer.reference.width,
        scorer.reference.height,
        if scorer.variance.is_some() {
            ", the reference's noise taken out"
        } else {
            ""
        },
        a.time_limit,
        match a.photons {
            crate::cli::PhotonRule::Fixed => "the render's, the same for every count",
            crate::cli::PhotonRule::PerWorker => "the render's times the workers",
        },
        a.rounds,
        a.workers
            .iter()
            .map(|w| w.to_string())
            .collect::<Vec<_>>()
            .join(", "),
        if a.running.connect.is_empty() {
            format!("{} thread(s) each", a.threads)
        } else {
            format!("running workers at {}", a.running.connect.join(","))
        }
    ));
    let runs = time_to_error::run(a, &scorer, |r| {
        let last = r.curve.last().copied().unwrap_or_default();
        say(format!(
            "round {} {} worker(s): {} iterations of {} photons in {:.1} s, error {:.5}",
            r.round, r.workers, last.1, r.photons_per_iteration, last.0, last.3
        ))
    })
    .await?;
    let Some(e) = time_to_error::target(a, &runs) else {
        return Err(BenchError::Usage(
            "no target error: the first render did no iteration within half the budget (give --error)".into(),
        ));
    };
    let how = if a.error.is_some() {
        "--error"
    } else {
        "the first count's error at half the budget, round 0"
    };
    say(format!("target error {e:.5} ({how})"));
    let outcomes = time_to_error::outcomes(&runs, e, a.time_limit);
    say(format!(
        "{:>7} {:>5} {:>10} {:>10} {:>8} {:>12} {:>8}",
        "workers", "round", "photons/it", "s to E", "iters", "E at budget", "speedup"
    ));
    for o in &outcomes {
        say(format!(
            "{:>7} {:>5} {:>10} {:>10} {:>8} {:>12} {:>8}",
            o.workers,
            o.round,
            o.photons_per_iteration,
            o.to_error.map_or("-".into(), |p| format!("{:.2}", p.0)),
            o.to_error.map_or("-".into(), |p| p.1.to_string()),
            o.at_budget.map_or("-".into(), |v| format!("{v:.5}")),
            o.speedup.map_or("-".into(), |v| format!("{v:.3}")),
        ));
    }
    let mut counts: Vec<(u32, Vec<f64>)> = Vec::new();
    for &n in &a.workers {
        let s: Vec<f64> = outcomes
            .iter()
            .filter(|o| o.workers == n)
            .filter_map(|o| o.speedup)
            .collect();
        if !s.is_empty() {
            let mean = s.iter().sum::<f64>() / s.len() as f64;
            let (lo, hi) = s
                .iter()
                .fold((f64::MAX, 0f64), |m, &v| (m.0.min(v), m.1.max(v)));
            say(format!(
                "{n} worker(s): time-to-error speed-up {mean:.3} (rounds {lo:.3} to {hi:.3}), efficiency {:.3}",
                mean / n as f64
            ));
        }
        counts.push((n, s));
    }
    if let Some(dir) = &a.out {
        let csv = dir.join("time_to_error.csv");
        std::fs::write(&csv, time_to_error::to_csv(&outcomes, e))
            .map_err(|e| FileError::new(&csv, "cannot write", e))?;
        let rows: Vec<table::Row> = runs.iter().flat_map(|r| r.rows()).collect();
        let curves = dir.join("time_to_error_curves.csv");
        std::fs::write(&curves, table::to_csv(&rows))
            .map_err(|e| FileError::new(&curves, "cannot write", e))?;
        let lines: Vec<_> = runs
            .iter()
            .map(|r| {
                (
                    format!("{} worker(s) round {}", r.workers, r.round),
                    r.rows(),
                    None,
                )
            })
            .collect();
        let png = dir.join("time_to_error.png");
        plot::accuracy(
            &png,
            &format!("8 x 8-block error against time (target {e:.4})"),
            "relative RMSE of 8 x 8 blocks",
            &lines,
        )?;
        let speed = dir.join("speedup.png");
        plot::speedup(&speed, "time-to-error speed-up against workers", &counts)?;
        say(format!(
            "sppm: wrote {}, {}, {} and {}",
            csv.display(),
            curves.display(),
            png.display(),
            speed.display()
        ));
    }
    Ok(())
}

/// `sppm bench model`: the terms from the runs named, then a row per
/// worker count; `model.csv` in `--out`.
pub fn model_command(
    a: &crate::cli::ModelArgs,
    say: &mut dyn FnMut(String),
) -> Result<(), BenchError> {
    let read = |p: &std::path::Path| {
        std::fs::read_to_string(p)
            .map_err(|e| BenchError::File(FileError::new(p, "cannot read", e)))
    };
    let bench_cores = a.bench_cores.map_or_else(
        || std::thread::available_parallelism().map_or(1, |n| n.get()) as f64,
        |c| c as f64,
    );
    let relay_child = a.relay_ms * 1e-3 * bench_cores / 16.0;
    let t = model::terms(
        &read(&a.run)?,
        &read(&a.replay)?,
        relay_child,
        a.encode_ms * 1e-3,
    )
    .map_err(|e| BenchError::Usage(e.to_string()))?;
    let s = model::Shape {
        cores: a.cores,
        photons_per_core: a.photons_per_core,
        link: a.link_gbits * 1e9 / 8.0,
        latency: a.latency_ms * 1e-3,
        fan_in: a.fan_in as usize,
        coordinator_fan_in: a.coordinator_fan_in as usize,
        stripes: a.take_stripes as usize,
    };
    say(format!(
        "sppm: a model of weak scaling, every term measured here but the latency: workers of {} cores tracing {} photons per core an iteration, links of {} Gbit/s with {} ms one way (assumed), fan-in {}, coordinator fan-in {}, {} stripes",
        a.cores,
        a.photons_per_core,
        a.link_gbits,
        a.latency_ms,
        a.fan_in,
        a.coordinator_fan_in,
        a.take_stripes
    ));
    say(format!(
        "terms: photon {:.2} us a core, camera pass {:.0} ms of a core, one take {:.1} ms, partial {:.2} MB, radii {:.0} kB, merge {:.1} ms, decode {:.1} ms, relay {:.1} ms of a core a child, encode {:.1} ms, coordinator {:.0} us a worker + {:.0} ms",
        t.photon * 1e6,
        t.camera * 1e3,
        t.take_one * 1e3,
        t.partial_bytes / 1e6,
        t.radii_bytes / 1e3,
        t.merge * 1e3,
        t.decode * 1e3,
        t.relay_child * 1e3,
        t.encode * 1e3,
        t.cpu_per_worker * 1e6,
        t.cpu_fixed * 1e3
    ));
    say(format!(
        "{:>8} {:>8} {:>6} {:>7} {:>7} {:>8} {:>7} {:>7} {:>7} {:>9} {:>7}  limit",
        "workers",
        "s/iter",
        "eff",
        "cam ms",
        "trace",
        "calls ms",
        "radii",
        "take",
        "merge",
        "coord ms",
        "coord%"
    ));
    let counts: Vec<usize> = a.workers.iter().map(|&w| w as usize).collect();
    let rows = model::model(&t, &s, &counts);
    let mut csv = String::from(
        "workers,seconds_per_iteration,efficiency,camera,trace,dispatch,radii,take,merge,coordinator_cpu,coordinator_share,limit\n",
    );
    for r in &rows {
        say(format!(
            "{:>8} {:>8.3} {:>6.2} {:>7.1} {:>7.1} {:>8.1} {:>7.1} {:>7.1} {:>7.1} {:>9.1} {:>6.1}%  {}",
            r.workers,
            r.seconds,
            r.efficiency,
            r.camera * 1e3,
            r.trace * 1e3,
            r.dispatch * 1e3,
            r.radii * 1e3,
            r.take * 1e3,
            r.merge * 1e3,
            r.coordinator_cpu * 1e3,
            r.coordinator_share * 1e2,
            r.limit
        ));
        csv += &format!(
            "{},{:.5},{:.4},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.5},{:.4},{}\n",
            r.workers,
            r.seconds,
            r.efficiency,
            r.camera,
            r.trace,
            r.dispatch,
            r.radii,
            r.take,
            r.merge,
            r.coordinator_cpu,
            r.coordinator_share,
            r.limit
        );
    }
    if let Some(dir) = &a.out {
        std::fs::create_dir_all(dir).map_err(|e| FileError::new(dir, "cannot create", e))?;
        let path = dir.join("model.csv");
        std::fs::write(&path, csv).map_err(|e| FileError::new(&path, "cannot write", e))?;
        say(format!("sppm: wrote {}", path.display()));
    }
    super::error_model::report(a, (&t, &s), &counts, say)
}

/// Each table's integrators as plot lines, with their slopes after `from`.
fn lines_of(tables: &[Vec<table::Row>], from: f64) -> Vec<(String, Vec<table::Row>, Option<f64>)> {
    let mut lines = Vec::new();
    for t in tables {
        for (name, slope, _) in accuracy::slopes(t, from) {
            let own: Vec<_> = t.iter().filter(|r| r.integrator == name).cloned().collect();
            lines.push((name, own, slope));
        }
    }
    lines
}

fn y_label(net: bool) -> &'static str {
    if net {
        "relative RMSE (reference noise removed)"
    } else {
        "relative RMSE"
    }
}

/// `sppm bench plot`: the figure again from CSVs.
pub fn plot_command(
    csvs: &[std::path::PathBuf],
    out: &std::path::Path,
    fit_from: Option<f64>,
    title: &str,
    say: &mut dyn FnMut(String),
) -> Result<(), BenchError> {
    let mut tables = Vec::new();
    for p in csvs {
        tables.push(table::read_csv(p)?);
    }
    let last = tables
        .iter()
        .flatten()
        .map(|r| r.seconds)
        .fold(0.0, f64::max);
    let from = fit_from.unwrap_or(last / 30.0);
    // The label follows our own table, the first.
    let net = tables
        .first()
        .into_iter()
        .flatten()
        .all(|r| r.relative_rmse_net.is_some());
    let lines = lines_of(&tables, from);
    for (name, _, slope) in &lines {
        say(format!(
            "{name}: slope {}",
            slope.map_or("-".into(), |s| format!("{s:.3}"))
        ));
    }
    plot::accuracy(
        out,
        &format!("{title} (slopes fitted after {from:.1} s)"),
        y_label(net),
        &lines,
    )?;
    say(format!("sppm: wrote {}", out.display()));
    Ok(())
}
