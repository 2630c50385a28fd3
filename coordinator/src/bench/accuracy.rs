//! `sppm bench accuracy`: every integrator gets the same time budget on the
//! same workers; at checkpoints spaced logarithmically in time its image is
//! compared with the reference.
//!
//! - sppm, ppm: the running estimate after an iteration, recorded when the
//!   elapsed time has grown by 2^(1/4) since the last record.
//! - pt, pm: passes of growing sample counts, as `sppm render
//!   --time-limit` renders them ([`crate::passes`]).

use super::BenchError;
use super::Session;
use super::table::Row;
use crate::cli::{AccuracyArgs, Cli, Command, Integrator, RenderArgs};
use crate::compare::{compare_masked, read_exr};
use crate::output::Image;
use crate::passes::{Passes, pass_seed};
use crate::settings;
use std::sync::Arc;
use std::time::Duration;

/// Records grow by this factor in time (four per octave).
const RECORD_STEP: f64 = 1.189_207_115; // 2^(1/4)

/// The reference, and its noise when a variance image sits beside it.
pub struct Scorer {
    pub reference: Image,
    /// Mean over the kept pixels and channels of the reference's variance.
    pub variance: Option<f64>,
    /// The pixels compared.
    pub keep: Vec<bool>,
}

impl Scorer {
    /// Reads `reference` and `<stem>.variance.exr` beside it, if there;
    /// with `exclude_above`, leaves out the pixels near brighter values.
    pub fn open(
        reference: &std::path::Path,
        exclude_above: Option<f64>,
    ) -> Result<Scorer, BenchError> {
        let img = read_exr(reference)?;
        let keep = match exclude_above {
            Some(v) => crate::compare::mask_above(&img, v),
            None => vec![true; img.width as usize * img.height as usize],
        };
        if let Some(v) = exclude_above {
            let gone = keep.iter().filter(|k| !**k).count();
            eprintln!(
                "sppm: leaving out {gone} of {} pixels (within one pixel of a reference value above {v})",
                keep.len()
            );
        }
        let kept = keep.iter().filter(|k| **k).count().max(1) as f64;
        let stem = reference
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        let vpath = reference.with_file_name(format!("{stem}.variance.exr"));
        let variance = if vpath.exists() {
            let v = read_exr(&vpath)?;
            if (v.width, v.height) != (img.width, img.height) {
                return Err(crate::compare::CompareError::Sizes(format!(
                    "{}: {}x{}, the reference {}x{}",
                    vpath.display(),
                    v.width,
                    v.height,
                    img.width,
                    img.height
                ))
                .into());
            }
            let sum: f64 = v
                .rgb
                .chunks_exact(3)
                .zip(&keep)
                .filter(|(_, k)| **k)
                .map(|(p, _)| p.iter().map(|&x| x.max(0.0) as f64).sum::<f64>())
                .sum();
            Some(sum / (3.0 * kept))
        } else {
            None
        };
        Ok(Scorer {
            reference: img,
            variance,
            keep,
        })
    }

    /// One row: `img` against the reference.
    pub fn row(
        &self,
        integrator: &str,
        seconds: f64,
        samples: u64,
        iterations: u64,
        img: &Image,
    ) -> Result<Row, BenchError> {
        let c = compare_masked(img, &self.reference, &self.keep)?;
        let mean = c.reference_means.iter().sum::<f64>() / 3.0;
        // E[mse(image, reference)] = mse(image, truth) + var(reference),
        // for an image independent of the reference.
        let net = self
            .variance
            .map(|v| (c.rmse * c.rmse - v).max(0.0).sqrt() / mean);
        Ok(Row {
            integrator: integrator.to_string(),
            seconds,
            samples,
            iterations,
            rmse: c.rmse,
            relative_rmse: c.relative_rmse,
            block_rmse: c.block_rmse,
            relative_block_rmse: c.relative_block_rmse,
            relative_rmse_net: net,
        })
    }
}

/// `sppm render` arguments for one integrator: the benchmark's size and
/// seed, then the user's `--flags` for it (pm by default uses the
/// irradiance cache, a = 0.2: without it a pass at this size takes minutes).
fn render_args(
    a: &AccuracyArgs,
    integrator: Integrator,
    width: u32,
    height: u32,
) -> Result<RenderArgs, BenchError> {
    let name = format!("{integrator:?}").to_lowercase();
    let mut argv = render_argv(&a.scene, width, height, a.seed);
    argv.extend(["--integrator".to_string(), name.clone()]);
    let mut given = false;
    for f in &a.flags {
        let Some((who, flags)) = f.split_once('=') else {
            return Err(BenchError::Usage(format!(
                "--flags {f:?}: give INTEGRATOR=FLAGS, e.g. 'pm=--pm-k 50'"
            )));
        };
        if who.trim() == name {
            argv.extend(flags.split_whitespace().map(String::from));
            given = true;
        }
    }
    if integrator == Integrator::Pm && !given {
        argv.extend(["--irradiance-cache".to_string(), "0.2".to_string()]);
    }
    parse_render(&argv, &format!("--flags for {name}"))
}

/// `sppm render SCENE` quietly at a benchmark's size and seed, as argv.
pub(super) fn render_argv(scene: &std::path::Path, w: u32, h: u32, seed: u64) -> Vec<String> {
    let scene = scene.to_string_lossy().into_owned();
    let (w, h, seed) = (w.to_string(), h.to_string(), seed.to_string());
    [
        "sppm",
        "render",
        &scene,
        "--out",
        "bench.exr",
        "--quiet",
        "--width",
        &w,
        "--height",
        &h,
        "--seed",
        &seed,
    ]
    .iter()
    .map(|s| s.to_string())
    .collect()
}

/// [`render_argv`], then a benchmark's `--flags`, parsed as `sppm render`
/// parses them: a bad flag is refused by name.
pub(super) fn render_with_flags(
    scene: &std::path::Path,
    (w, h, seed): (u32, u32, u64),
    flags: Option<&str>,
) -> Result<RenderArgs, BenchError> {
    let mut argv = render_argv(scene, w, h, seed);
    argv.extend(
        flags
            .into_iter()
            .flat_map(str::split_whitespace)
            .map(String::from),
    );
    parse_render(&argv, "--flags")
}

/// `argv` (`sppm render ...`) as the render's arguments; a refusal names
/// `what` gave the flags.
pub(super) fn parse_render(argv: &[String], what: &str) -> Result<RenderArgs, BenchError> {
    match Cli::try_parse_given(argv) {
        Ok(Cli {
            command: Command::Render(r),
        }) => Ok(*r),
        Ok(_) => unreachable!("argv starts with render"),
        Err(e) => Err(BenchError::Usage(format!(
            "{what}: {}",
            e.to_string().lines().next().unwrap_or_default()
        ))),
    }
}

/// Runs every integrator for the budget; returns the rows in order.
pub async fn run(a: &AccuracyArgs, mut log: impl FnMut(&Row)) -> Result<Vec<Row>, BenchError> {
    let scorer = Scorer::open(&a.reference, a.exclude.exclude_above)?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get()) as u32;
    // As `sppm render`: one worker with every core, unless told.
    let n = a.workers.unwrap_or(1);
    let mut session = Session::start(&a.scene, n, (cores / n).max(1), None).await?;
    let (w, h) = (scorer.reference.width, scorer.reference.height);
    let budget = Duration::from_secs_f64(a.time_limit);
    let mut rows = Vec::new();
    for &integrator in &a.integrators {
        let args = render_args(a, integrator, w, h)?;
        let name = format!("{integrator:?}").to_lowercase();
        let mut push = |r: Row, rows: &mut Vec<Row>| {
            log(&r);
            rows.push(r);
        };
        match integrator {
            Integrator::Sppm | Integrator::Ppm => {
                let mut s = settings::progressive(&args, w, h, &session.info)?;
                s.iterations = 1 << 40;
                s.time_limit = Some(budget);
                let mut next = 0.0;
                let mut failed = None;
                session
                    .progressive(&s, |r, elapsed, _, _| {
                        let t = elapsed.as_secs_f64();
                        if t >= next || elapsed >= budget {
                            next = t * RECORD_STEP;
                            match scorer.row(&name, t, r.photons, r.iterations, &r.image()) {
                                Ok(row) => push(row, &mut rows),
                                Err(e) => {
                                    failed.get_or_insert(e);
                                    return true;
                                }
                            }
                        }
                        false
                    })
                    .await?;
                if let Some(e) = failed {
                    return Err(e);
                }
            }
            Integrator::Pt | Integrator::Pm => {
                let mut passes = Passes::new(a.time_limit, u64::MAX, w, h);
                while let Some(k) = passes.next() {
                    let seed = pass_seed(a.seed, passes.passes);
                    let img = render_pass(&mut session, &args, integrator, k, seed, w, h).await?;
                    passes.add(&img, k);
                    let row = scorer.row(
                        &name,
                        passes.elapsed(),
                        passes.spp * w as u64 * h as u64,
                        passes.passes,
                        &passes.mean(),
                    )?;
                    push(row, &mut rows);
                }
            }
        }
    }
    Ok(rows)
}

async fn render_pass(
    session: &mut Session,
    args: &RenderArgs,
    integrator: Integrator,
    spp: u32,
    seed: u64,
    w: u32,
    h: u32,
) -> Result<Image, BenchError> {
    let none = Arc::new(|_| {});
    if integrator == Integrator::Pt {
        let hash = session.cluster.scene_hash();
        let mut t = settings::pt_request(args, &hash, w, h);
        (t.spp, t.seed) = (spp, seed);
        Ok(crate::tiles::render(
            &mut session.cluster,
            t,
            args.tiled.tile_size,
            crate::tiles::Takers::Newcomers,
            none,
        )
        .await?)
    } else {
        let hash = session.cluster.scene_hash();
        let mut run = settings::pm_run(args, &hash, w, h, &session.info);
        (run.template.spp, run.template.seed) = (spp, seed);
        let (img, ..) = crate::pm::render(&mut session.cluster, &run, none).await?;
        Ok(img)
    }
}

/// The fitted slope of each integrator's error against time, over the
/// rows at or after `from` seconds.
pub fn slopes(rows: &[Row], from: f64) -> Vec<(String, Option<f64>, usize)> {
    let mut names: Vec<&str> = Vec::new();
    for r in rows {
        if !names.contains(&r.integrator.as_str()) {
            names.push(&r.integrator);
        }
    }
    names
        .into_iter()
        .map(|n| {
            let pts: Vec<(f64, f64)> = rows
                .iter()
                .filter(|r| r.integrator == n && r.seconds >= from)
                .map(|r| (r.seconds, r.error()))
                .collect();
            (n.to_string(), crate::fit::log_log_slope(&pts), pts.len())
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reference_noise_comes_out_in_quadrature_and_an_exact_image_scores_zero() {
        let mut reference = Image::new(2, 1);
        reference.rgb = vec![2.0; 6];
        let scorer = Scorer {
            reference: reference.clone(),
            variance: Some(0.25),
            keep: vec![true; 2],
        };
        // Exact: zero, not 0/0.
        let r = scorer.row("x", 1.0, 1, 1, &reference).unwrap();
        assert_eq!((r.rmse, r.relative_rmse_net), (0.0, Some(0.0)));
        // Off by 1 everywhere: mse 1, less the reference's 0.25, over the mean 2.
        let mut img = reference.clone();
        img.rgb.iter_mut().for_each(|v| *v += 1.0);
        let r = scorer.row("x", 1.0, 1, 1, &img).unwrap();
        assert!((r.relative_rmse - 0.5).abs() < 1e-12);
        assert!((r.relative_rmse_net.unwrap() - 0.75f64.sqrt() / 2.0).abs() < 1e-12);
    }
}
