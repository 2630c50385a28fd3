//! `sppm bench time-to-error`: how much sooner an image is done with more
//! workers. Photons per second answer another question: an image is done
//! when its error is low enough, and photons in bigger iterations are not
//! worth the same (each iteration gives a pixel one new eye ray, and the
//! radius shrinks per iteration, not per photon).
//!
//! For each worker count, in rounds that interleave the counts (this
//! host's figures move 13-20% between rounds), SPPM renders for a time
//! budget and every iteration's image is scored against a reference: the
//! relative RMSE of 8 x 8 block means, net of the reference's own noise
//! where its variance is known. Reported per count and round: the wall
//! time at which that error first falls to E, and the error at the budget
//! (equal time). The benchmark's own scoring is not counted in the times.
//!
//! Within a round every count renders the same seed, and with the same
//! photons per iteration (`--photons fixed`) the images are the same bits
//! for any worker count: the iteration that reaches E is the same, and
//! only the time to it differs. With `--photons per-worker` the iterations
//! grow with the workers (weak scaling) and so do their images.

use super::BenchError;
use super::Session;
use super::accuracy::Scorer;
use super::table::Row;
use crate::cli::{PhotonRule, RenderArgs, TimeToErrorArgs};
use crate::compare::compare_masked;
use crate::settings;
use std::time::{Duration, Instant};

/// One render of one worker count in one round.
#[derive(Clone, Debug)]
pub struct Run {
    pub workers: u32,
    pub round: u32,
    pub seed: u64,
    pub photons_per_iteration: u64,
    /// Every iteration's (seconds, iterations, photons, block error).
    pub curve: Vec<(f64, u64, u64, f64)>,
}

impl Run {
    /// The first time the error is at most `e`, with its iteration.
    pub fn time_to(&self, e: f64) -> Option<(f64, u64)> {
        self.curve
            .iter()
            .find(|p| p.3 <= e)
            .map(|&(t, i, _, _)| (t, i))
    }

    /// The error of the last iteration done by `t` seconds.
    pub fn error_at(&self, t: f64) -> Option<f64> {
        self.curve.iter().rev().find(|p| p.0 <= t).map(|p| p.3)
    }

    /// The rows for `accuracy.csv`'s format and plot, one per iteration
    /// that grew the time by 2^(1/8) (the curve, not every iteration),
    /// named "N worker(s) round R" (no comma: a CSV cell).
    pub fn rows(&self) -> Vec<Row> {
        let name = format!("{} worker(s) round {}", self.workers, self.round);
        let mut next = 0.0;
        let mut out = Vec::new();
        for &(t, i, photons, e) in &self.curve {
            if t >= next {
                next = t * 1.090_507_732_665_257_7;
                out.push(Row {
                    integrator: name.clone(),
                    seconds: t,
                    samples: photons,
                    iterations: i,
                    rmse: f64::NAN,
                    relative_rmse: e,
                    block_rmse: f64::NAN,
                    relative_block_rmse: e,
                    relative_rmse_net: Some(e),
                });
            }
        }
        out
    }
}

/// The error `time_to_error` counts: the relative RMSE of 8 x 8 block
/// means, with the reference's noise (its mean variance over the 64
/// pixels of a block, independent pixels) taken out in quadrature.
fn block_error(scorer: &Scorer, img: &crate::output::Image) -> Result<f64, BenchError> {
    let c = compare_masked(img, &scorer.reference, &scorer.keep)?;
    let mean = c.reference_means.iter().sum::<f64>() / 3.0;
    let noise = scorer.variance.unwrap_or(0.0) / 64.0;
    Ok((c.block_rmse * c.block_rmse - noise).max(0.0).sqrt() / mean.max(1e-30))
}

/// `sppm render` arguments at the benchmark's size and seed, then `--flags`:
/// checked before anything is said or started.
pub fn render_args(
    a: &TimeToErrorArgs,
    w: u32,
    h: u32,
    seed: u64,
) -> Result<RenderArgs, BenchError> {
    super::accuracy::render_with_flags(&a.scene, (w, h, seed), a.flags.as_deref())
}

/// Renders one count for the budget, scoring every iteration.
async fn one_run(
    a: &TimeToErrorArgs,
    scorer: &Scorer,
    workers: u32,
    round: u32,
) -> Result<Run, BenchError> {
    let mut session = Session::for_count(&a.scene, workers, a.threads, None, &a.running).await?;
    let k = a.scale;
    let (w, h) = (scorer.reference.width * k, scorer.reference.height * k);
    let seed = a.seed + round as u64;
    let mut args = render_args(a, w, h, seed)?;
    let mut s = settings::progressive(&args, w, h, &session.info)?;
    if a.photons == PhotonRule::PerWorker {
        // Again from the flags, so that what follows the photons (the
        // radius steps, the eye rays) follows them here too.
        args.progressive.photons_per_iteration = Some(s.photons_per_iteration * workers as u64);
        s = settings::progressive(&args, w, h, &session.info)?;
    }
    s.iterations = 1 << 40;
    // The budget is the run's own clock less the scoring's; the run's
    // limit leaves room for the scoring it also counts.
    s.time_limit = None;
    let budget = Duration::from_secs_f64(a.time_limit);
    let mut run = Run {
        workers,
        round,
        seed,
        photons_per_iteration: s.photons_per_iteration,
        curve: Vec::new(),
    };
    let mut scoring = Duration::ZERO;
    let mut failed = None;
    session
        .progressive(&s, |r, elapsed, _, _| {
            let started = Instant::now();
            let t = elapsed.saturating_sub(scoring);
            let img = r.image().mean_of_blocks(k);
            match block_error(scorer, &img) {
                Ok(e) => run
                    .curve
                    .push((t.as_secs_f64(), r.iterations, r.photons, e)),
                Err(e) => {
                    failed.get_or_insert(e);
                    return true;
                }
            }
            scoring += started.elapsed();
            t >= budget
        })
        .await?;
    match failed {
        Some(e) => Err(e),
        None => Ok(run),
    }
}

/// Every round of every count, rounds outermost (A, B, A, B ...);
/// `log` sees each run as it ends.
pub async fn run(
    a: &TimeToErrorArgs,
    scorer: &Scorer,
    mut log: impl FnMut(&Run),
) -> Result<Vec<Run>, BenchError> {
    let mut runs = Vec::new();
    for round in 0..a.rounds {
        for &n in &a.workers {
            let r = one_run(a, scorer, n, round).await?;
            log(&r);
            runs.push(r);
        }
    }
    Ok(runs)
}

/// The target error: `--error`, or else the error the first count's first
/// round reached at half the budget (so every count can reach it).
pub fn target(a: &TimeToErrorArgs, runs: &[Run]) -> Option<f64> {
    a.error
        .or_else(|| runs.first().and_then(|r| r.error_at(a.time_limit / 2.0)))
}

/// One line of the outcome: a count in a round.
#[derive(Clone, Debug, PartialEq)]
pub struct Outcome {
    pub workers: u32,
    pub round: u32,
    pub photons_per_iteration: u64,
    /// Seconds and iterations to the target error, if reached.
    pub to_error: Option<(f64, u64)>,
    /// The error at the budget (the last iteration within it).
    pub at_budget: Option<f64>,
    /// The round's first count's time to error over this one's.
    pub speedup: Option<f64>,
}

/// The outcomes of `runs` at target `e` and budget `budget`.
pub fn outcomes(runs: &[Run], e: f64, budget: f64) -> Vec<Outcome> {
    runs.iter()
        .map(|r| {
            let to_error = r.time_to(e);
            let first = runs.iter().find(|o| o.round == r.round);
            let speedup = match (first.and_then(|f| f.time_to(e)), to_error) {
                (Some((t1, _)), Some((t, _))) if t > 0.0 => Some(t1 / t),
                _ => None,
            };
            Outcome {
                workers: r.workers,
                round: r.round,
                photons_per_iteration: r.photons_per_iteration,
                to_error,
                at_budget: r.error_at(budget),
                speedup,
            }
        })
        .collect()
}

/// `time_to_error.csv`.
pub fn to_csv(o: &[Outcome], e: f64) -> String {
    let mut s = String::from(
        "workers,round,photons_per_iteration,target_error,seconds_to_error,iterations_to_error,error_at_budget,speedup\n",
    );
    let opt = |v: Option<f64>| v.map_or(String::new(), |v| format!("{v:.6}"));
    for x in o {
        s += &format!(
            "{},{},{},{e:.6},{},{},{},{}\n",
            x.workers,
            x.round,
            x.photons_per_iteration,
            opt(x.to_error.map(|p| p.0)),
            x.to_error.map_or(String::new(), |p| p.1.to_string()),
            opt(x.at_budget),
            opt(x.speedup),
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(workers: u32, round: u32, seconds_per_iteration: f64) -> Run {
        // The error of iteration i is 1 / sqrt(i), for any worker count.
        let curve = (1..=100)
            .map(|i| {
                let t = i as f64 * seconds_per_iteration;
                (t, i, i * 1000, 1.0 / (i as f64).sqrt())
            })
            .collect();
        Run {
            workers,
            round,
            seed: round as u64,
            photons_per_iteration: 1000,
            curve,
        }
    }

    #[test]
    fn time_to_error_is_the_first_iteration_at_the_target() {
        let runs = [run(1, 0, 1.0), run(2, 0, 0.6), run(1, 1, 1.1)];
        // 1 / sqrt(i) <= 0.2 first at i = 25.
        let o = outcomes(&runs, 0.2, 30.0);
        assert_eq!(o[0].to_error, Some((25.0, 25)));
        assert_eq!(o[1].to_error.map(|p| p.1), Some(25));
        assert!((o[1].speedup.unwrap() - 1.0 / 0.6).abs() < 1e-12);
        // Round 1's own first count is its yardstick.
        assert_eq!(o[2].speedup, Some(1.0));
        // At 30 s, one worker has done 30 iterations; two, 50.
        assert!((o[0].at_budget.unwrap() - 1.0 / 30f64.sqrt()).abs() < 1e-12);
        assert!((o[1].at_budget.unwrap() - 1.0 / 50f64.sqrt()).abs() < 1e-12);
        // Out of reach: no time, no speed-up.
        let far = outcomes(&runs, 0.01, 30.0);
        assert!(
            far.iter()
                .all(|x| x.to_error.is_none() && x.speedup.is_none())
        );
        let csv = to_csv(&o, 0.2);
        assert!(
            csv.lines()
                .nth(2)
                .unwrap()
                .starts_with("2,0,1000,0.200000,15.000000,25,")
        );
    }
}
