//! `sppm bench scaling`: SPPM iterations with 1, 2, 4 ... workers (local,
//! running, or replay workers for the coordinator's load test), measured
//! at the coordinator ([`IterationCost`]): the table and `scaling.csv`.
//! What larger clusters would do is `sppm bench model`'s ([`super::model`]),
//! from these measurements.

use super::BenchError;
use super::Session;
use crate::cli::ScalingArgs;
use crate::settings::ProgressiveSettings;
use crate::sppm::run::IterationCost;

/// The measured figures of one worker count, per iteration (means).
#[derive(Clone, Debug, Default)]
pub struct Measured {
    pub workers: u32,
    pub threads: u32,
    pub iterations: u64,
    pub pixels: u64,
    pub photons_per_iteration: u64,
    pub batches: f64,
    pub seconds: f64,
    pub camera_busy: f64,
    pub photon_busy: f64,
    pub merge: f64,
    /// Coordinator wall seconds of the camera pass, the photon batches and
    /// taking the partials.
    pub camera_wall: f64,
    pub trace_wall: f64,
    pub take_wall: f64,
    /// Coordinator seconds decoding and checking partials (summed).
    pub check: f64,
    /// Photon ranges traced again apart (brought twice).
    pub apart: f64,
    pub sent: f64,
    pub received: f64,
    /// CPU seconds of the coordinator process (all its threads).
    pub cpu: f64,
}

impl Measured {
    pub fn photons_per_second(&self) -> f64 {
        self.photons_per_iteration as f64 / self.seconds.max(1e-12)
    }
    /// Bytes per second the coordinator received.
    pub fn received_per_second(&self) -> f64 {
        self.received / self.seconds.max(1e-12)
    }
    /// Share of the workers' own time spent on the camera pass.
    pub fn camera_share(&self) -> f64 {
        self.camera_busy / (self.camera_busy + self.photon_busy).max(1e-12)
    }
    /// Share of the workers' wall time not spent computing: waiting at the
    /// iteration barrier (for the last batch, the merge, the next camera
    /// pass's call), and in transit.
    pub fn idle_share(&self) -> f64 {
        let wall = self.workers as f64 * self.seconds;
        ((wall - self.camera_busy - self.photon_busy) / wall.max(1e-12)).max(0.0)
    }
}

/// The means of `costs` with each iteration's wall seconds.
fn summarise(costs: &[(IterationCost, f64)], s: &ProgressiveSettings, threads: u32) -> Measured {
    let n = costs.len().max(1) as f64;
    let mean = |f: &dyn Fn(&IterationCost, f64) -> f64| {
        costs.iter().map(|(c, t)| f(c, *t)).sum::<f64>() / n
    };
    Measured {
        workers: costs.first().map_or(0, |c| c.0.workers as u32),
        threads,
        iterations: costs.len() as u64,
        pixels: s.iteration.width as u64 * s.iteration.height as u64,
        photons_per_iteration: s.photons_per_iteration,
        batches: mean(&|c, _| c.batches as f64),
        seconds: mean(&|_, t| t),
        camera_busy: mean(&|c, _| c.camera_busy),
        photon_busy: mean(&|c, _| c.photon_busy),
        merge: mean(&|c, _| c.merge),
        camera_wall: mean(&|c, _| c.camera_wall),
        trace_wall: mean(&|c, _| c.trace_wall),
        take_wall: mean(&|c, _| c.take_wall),
        check: mean(&|c, _| c.check),
        apart: mean(&|c, _| c.apart as f64),
        sent: mean(&|c, _| c.sent as f64),
        received: mean(&|c, _| c.received as f64),
        cpu: mean(&|c, _| c.cpu),
    }
}

/// `sppm render SCENE --width W --height H`, then `--flags`, parsed: the
/// benchmark checks it before it prints or starts anything, so a bad flag
/// is refused by name with nothing else said.
pub fn render_args(a: &ScalingArgs) -> Result<crate::cli::RenderArgs, BenchError> {
    super::accuracy::render_with_flags(&a.scene, (a.width, a.height, 0), a.flags.as_deref())
}

/// The iteration measured: the default render's (`sppm render SCENE
/// --width W --height H`, then `--flags`), declared where the render
/// declares it, with the benchmark's own counts, tree and camera pass, one
/// radius step an iteration, and the uniform photons of `auto` (photons
/// per second of the photons most renders trace). For the load test's
/// replay workers, one fixed initial radius instead of the footprints, so
/// that its requests are the same every iteration.
fn settings(
    a: &ScalingArgs,
    workers: u32,
    per: u64,
    info: &sppm_proto::pb::SceneInfo,
) -> Result<ProgressiveSettings, BenchError> {
    let mut s = crate::settings::progressive(&render_args(a)?, a.width, a.height, info)?;
    s.iterations = a.iterations + 1;
    s.photons_per_iteration = if a.weak || a.replay {
        per * workers as u64
    } else {
        per
    };
    s.batch = a.photon_batch;
    (s.fan_in, s.coordinator_fan_in) = (a.fan_in, a.coordinator_fan_in);
    (s.take_stripes, s.camera_pass) = (a.take_stripes, a.camera_pass);
    s.time_limit = None;
    // Photons per second: one step an iteration.
    s.radius_steps = 1;
    s.iteration.eye_rays = a.eye_rays;
    s.iteration.eye_points = a.eye_points.min(a.eye_rays);
    s.auto_chains = None;
    if a.replay {
        s.iteration.footprint = None;
    }
    Ok(s)
}

/// Measures one worker count: a warm-up iteration, then `iterations`.
pub async fn measure(a: &ScalingArgs, workers: u32) -> Result<Measured, BenchError> {
    let per = a
        .photons_per_iteration
        .unwrap_or(a.width as u64 * a.height as u64);
    let replay = if a.replay {
        Some(u32::try_from(per).map_err(|_| {
            BenchError::Usage(format!(
                "--replay: {per} photons per worker is more than a replay worker records"
            ))
        })?)
    } else {
        None
    };
    let mut session = Session::for_count(&a.scene, workers, a.threads, replay, &a.running).await?;
    let s = settings(a, workers, per, &session.info)?;
    let mut costs = Vec::new();
    let mut last = 0.0;
    session
        .progressive(&s, |r, elapsed, _, cost| {
            let t = elapsed.as_secs_f64();
            if r.iterations > 1 {
                costs.push((cost.clone(), t - last));
            }
            last = t;
            false
        })
        .await?;
    Ok(summarise(&costs, &s, a.threads))
}

/// A line a + b N through (N, y) by least squares (a constant for one point).
pub(crate) fn line(points: &[(f64, f64)]) -> (f64, f64) {
    let n = points.len() as f64;
    let mx = points.iter().map(|p| p.0).sum::<f64>() / n;
    let my = points.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = points.iter().map(|p| (p.0 - mx).powi(2)).sum();
    if sxx == 0.0 {
        return (my, 0.0);
    }
    let b = points.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / sxx;
    (my - b * mx, b)
}

/// The table, as printed and as `scaling.csv`.
pub fn to_csv(measured: &[Measured]) -> String {
    let mut s = String::from(
        "kind,workers,threads,iterations,pixels,photons_per_iteration,jobs,apart,seconds_per_iteration,photons_per_second,efficiency,bytes_sent_per_iteration,bytes_received_per_iteration,merge_seconds_per_iteration,camera_share,idle_share,camera_wall,trace_wall,take_wall,check_seconds,coordinator_cpu_seconds\n",
    );
    let one = measured
        .iter()
        .find(|m| m.workers == 1)
        .map(|m| m.photons_per_second());
    for m in measured {
        let eff = one.map_or(String::new(), |p1| {
            format!("{:.3}", m.photons_per_second() / (m.workers as f64 * p1))
        });
        s += &format!(
            "measured,{},{},{},{},{},{:.1},{:.1},{:.5},{:.0},{eff},{:.0},{:.0},{:.6},{:.3},{:.3},{:.5},{:.5},{:.5},{:.5},{:.5}\n",
            m.workers,
            m.threads,
            m.iterations,
            m.pixels,
            m.photons_per_iteration,
            m.batches,
            m.apart,
            m.seconds,
            m.photons_per_second(),
            m.sent,
            m.received,
            m.merge,
            m.camera_share(),
            m.idle_share(),
            m.camera_wall,
            m.trace_wall,
            m.take_wall,
            m.check,
            m.cpu
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_worker() -> Measured {
        Measured {
            workers: 1,
            threads: 1,
            iterations: 4,
            pixels: 65536,
            photons_per_iteration: 65536,
            batches: 4.0,
            seconds: 1.0,
            camera_busy: 0.1,
            photon_busy: 0.8,
            merge: 0.05,
            camera_wall: 0.1,
            trace_wall: 0.8,
            take_wall: 0.02,
            check: 0.01,
            apart: 0.0,
            sent: 1000.0,
            received: 100_000.0,
            cpu: 0.1,
        }
    }

    #[test]
    fn shares_are_of_the_workers_time() {
        let mut two = one_worker();
        two.workers = 2;
        two.seconds = 0.5;
        // 2 workers x 0.5 s of wall = 1 s; 0.9 s busy: 10% idle.
        assert!((two.idle_share() - 0.1).abs() < 1e-12);
        assert!((two.camera_share() - 0.1 / 0.9).abs() < 1e-12);
        assert!((two.photons_per_second() - 131072.0).abs() < 1e-6);
    }
}
