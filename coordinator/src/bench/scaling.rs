//! `sppm bench scaling`: SPPM iterations with 1, 2, 4 ... local workers,
//! measured at the coordinator ([`IterationCost`]), and a model of larger
//! counts built from the measured per-iteration costs.
//!
//! The model of one iteration with M workers and B batches:
//!
//!   T(M) = t_cam + ceil(B / M) t_batch + t_merge + bytes(M) / link + t_rpc
//!
//! - t_cam: one worker's camera pass. Every worker makes all visible points
//!   (docs/design.md: every worker makes every visible point), so it does not shrink with M.
//! - t_batch: one batch's worker seconds; the batches are the only divided work.
//! - t_merge: the coordinator's merge, serial after the last batch.
//! - bytes(M): a line fitted through the measured bytes per iteration
//!   (the radii go to every worker; one partial comes back per worker).
//! - t_rpc: what the one-worker iteration took beyond those terms (calls,
//!   (de)serialisation, scheduling), held constant.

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
    let mut session = if a.connect.is_empty() {
        Session::start(&a.scene, workers, a.threads, replay).await?
    } else {
        let Some(addrs) = a.connect.get(..workers as usize) else {
            return Err(BenchError::Usage(format!(
                "--workers {workers}: only {} --connect addresses",
                a.connect.len()
            )));
        };
        Session::connect(&a.scene, addrs, a.token.as_deref()).await?
    };
    let s = ProgressiveSettings {
        ppm: false,
        width: a.width,
        height: a.height,
        seed: 0,
        iterations: a.iterations + 1,
        photons_per_iteration: if a.weak || a.replay {
            per * workers as u64
        } else {
            per
        },
        batch: a.photon_batch,
        fan_in: a.fan_in,
        coordinator_fan_in: a.coordinator_fan_in,
        time_limit: None,
        alpha: 0.7,
        initial_radius: crate::settings::INITIAL_RADIUS_FOOTPRINTS
            * session.info.scene_diameter.max(1e-30)
            / a.width.max(a.height) as f64,
        max_depth: 0,
        aperture_radius: None,
        focus_distance: None,
        shutter: None,
        disk_kernel: false,
        flux: sppm_proto::codec::FluxUnit::for_power(session.info.light_power),
    };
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

/// One modelled worker count.
#[derive(Clone, Debug)]
pub struct Modelled {
    pub workers: u32,
    pub seconds: f64,
    pub photons_per_second: f64,
    pub efficiency: f64,
    pub sent: f64,
    pub received: f64,
    /// The largest term of T(M), named.
    pub limit: &'static str,
}

/// A line a + b N through (N, y) by least squares (a constant for one point).
fn line(points: &[(f64, f64)]) -> (f64, f64) {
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

/// T(M) for each of `counts`, from the measurement of the fewest workers
/// (the one least disturbed by sharing cores) and the bytes of all.
pub fn model(measured: &[Measured], counts: &[u32], link_gbits: f64) -> Vec<Modelled> {
    let Some(base) = measured.iter().min_by_key(|m| m.workers) else {
        return Vec::new();
    };
    let n0 = base.workers.max(1) as f64;
    let t_cam = base.camera_busy / n0;
    let b = base.batches.round().max(1.0);
    let t_batch = base.photon_busy / b;
    let bytes_per_s = link_gbits * 1e9 / 8.0;
    let sent = line(
        &measured
            .iter()
            .map(|m| (m.workers as f64, m.sent))
            .collect::<Vec<_>>(),
    );
    let recv = line(
        &measured
            .iter()
            .map(|m| (m.workers as f64, m.received))
            .collect::<Vec<_>>(),
    );
    let t_net = |m: f64| ((sent.0 + sent.1 * m) + (recv.0 + recv.1 * m)).max(0.0) / bytes_per_s;
    let work = |m: f64| (b / m).ceil() * t_batch;
    let t_rpc = (base.seconds - (t_cam + work(n0) + base.merge + t_net(n0))).max(0.0);
    let total = |m: f64| t_cam + work(m) + base.merge + t_net(m) + t_rpc;
    let t1 = total(1.0);
    counts
        .iter()
        .map(|&m| {
            let mf = m as f64;
            let terms = [
                (t_cam, "camera pass (duplicated on every worker)"),
                (
                    work(mf),
                    if mf >= b {
                        "photon batches (fewer batches than workers)"
                    } else {
                        "photon batches"
                    },
                ),
                (base.merge, "coordinator merge"),
                (t_net(mf), "coordinator link"),
                (t_rpc, "calls and scheduling"),
            ];
            let limit = terms
                .iter()
                .fold(terms[0], |a, t| if t.0 > a.0 { *t } else { a })
                .1;
            let t = total(mf);
            Modelled {
                workers: m,
                seconds: t,
                photons_per_second: base.photons_per_iteration as f64 / t,
                efficiency: t1 / (mf * t),
                sent: sent.0 + sent.1 * mf,
                received: recv.0 + recv.1 * mf,
                limit,
            }
        })
        .collect()
}

/// The table, as printed and as `scaling.csv`.
pub fn to_csv(measured: &[Measured], modelled: &[Modelled]) -> String {
    let mut s = String::from(
        "kind,workers,threads,iterations,seconds_per_iteration,photons_per_second,efficiency,bytes_sent_per_iteration,bytes_received_per_iteration,merge_seconds_per_iteration,camera_share,idle_share,camera_wall,trace_wall,take_wall,check_seconds,coordinator_cpu_seconds,limit\n",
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
            "measured,{},{},{},{:.5},{:.0},{eff},{:.0},{:.0},{:.6},{:.3},{:.3},{:.5},{:.5},{:.5},{:.5},{:.5},\n",
            m.workers,
            m.threads,
            m.iterations,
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
    for m in modelled {
        s += &format!(
            "model,{},,,{:.5},{:.0},{:.3},{:.0},{:.0},,,,,,,,,{}\n",
            m.workers, m.seconds, m.photons_per_second, m.efficiency, m.sent, m.received, m.limit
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
    fn the_model_reproduces_its_base_and_saturates_at_the_batch_count() {
        let base = one_worker();
        let m = model(std::slice::from_ref(&base), &[1, 2, 4, 8], 10.0);
        // T(1) is the measured iteration: the RPC term absorbs the rest.
        assert!((m[0].seconds - 1.0).abs() < 1e-9);
        assert!((m[0].efficiency - 1.0).abs() < 1e-12);
        // Two workers: half the batches each; the camera pass and merge stay.
        assert!((m[0].seconds - m[1].seconds - 0.4).abs() < 1e-9);
        // Beyond 4 workers (4 batches), nothing more to divide.
        assert!((m[2].seconds - m[3].seconds).abs() < 1e-12);
        assert!(m[3].efficiency < 0.5 * m[2].efficiency + 1e-9);
        assert!(m[3].limit.contains("camera") || m[3].limit.contains("fewer batches"));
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
