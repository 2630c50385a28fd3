//! The two commands: measure, print the table as it grows, write the files.

use super::BenchError;
use super::{accuracy, plot, scaling, table};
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

/// `sppm bench scaling`: each count measured, then the model.
pub async fn scaling_command(
    a: &crate::cli::ScalingArgs,
    say: &mut dyn FnMut(String),
) -> Result<(), BenchError> {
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
        a.photon_batch
            .map_or("4 a worker (at least 16384)".to_string(), |b| b.to_string()),
        if a.replay {
            "replay workers (a load generator: one real iteration replayed; the image means nothing)"
                .to_string()
        } else if !a.connect.is_empty() {
            format!("running workers at {}", a.connect.join(","))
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
            if !a.replay && a.connect.is_empty() && n * a.threads > cores {
                "  (oversubscribed)"
            } else {
                ""
            }
        ));
        measured.push(m);
    }
    // Replay workers trace nothing: there is no work to model from them.
    let modelled = if a.replay {
        say("no model: replay workers trace nothing (the table is the coordinator's load)".into());
        Vec::new()
    } else {
        scaling::model(&measured, &a.model, a.link_gbits)
    };
    if !modelled.is_empty() {
        say(format!(
            "model ({} Gbit/s link at the coordinator):",
            a.link_gbits
        ));
    }
    for m in &modelled {
        say(format!(
            "{:>8} {:>8.4} {:>12.0} {:>6.2} {:>11.0} {:>11.0}   limited by {}",
            m.workers, m.seconds, m.photons_per_second, m.efficiency, m.sent, m.received, m.limit
        ));
    }
    if let Some(dir) = &a.out {
        let csv = dir.join("scaling.csv");
        std::fs::write(&csv, scaling::to_csv(&measured, &modelled))
            .map_err(|e| FileError::new(&csv, "cannot write", e))?;
        say(format!("sppm: wrote {}", csv.display()));
    }
    Ok(())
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
