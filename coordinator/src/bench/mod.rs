//! `sppm bench`: how soon each integrator reaches a given error
//! ([`accuracy`]), and what each added worker buys ([`scaling`]). Both
//! drive real local worker processes over gRPC, as `sppm render` does;
//! [`plot`] draws the accuracy figure, [`table`] reads and writes the CSVs,
//! [`report`] prints the tables and writes the files.

pub mod accuracy;
pub mod plot;
pub mod report;
pub mod scaling;
pub mod table;

use crate::pool::{self, Credentials, LocalWorkers, Token, WorkerConn};
use crate::render::RenderError;
use sppm_proto::pb;

/// Local workers with the scene loaded.
pub struct Session {
    /// Kills the processes when dropped.
    pub _local: LocalWorkers,
    pub workers: Vec<WorkerConn>,
    pub info: pb::SceneInfo,
    pub hash: [u8; 32],
    pub bundle: pb::SceneBundle,
}

impl Session {
    /// Spawns `n` workers of `threads` threads each and gives them the scene.
    pub async fn start(
        scene: &std::path::Path,
        n: u32,
        threads: u32,
    ) -> Result<Session, RenderError> {
        let bundle = pb::SceneBundle::from_path(scene)?;
        let hash = bundle.content_hash();
        let secret = Token::random();
        let (local, addrs) = pool::spawn_local(n, threads, &secret).await?;
        let creds = Credentials {
            token: Token::new(Some(&secret))?,
            tls: None,
        };
        let mut workers = Vec::new();
        let mut info = None;
        for a in &addrs {
            let mut w = pool::connect(a, &creds).await?;
            info = Some(pool::load_scene(&mut w, &bundle, &hash).await?);
            workers.push(w);
        }
        let info = info.ok_or_else(|| RenderError::Usage("no workers".into()))?;
        Ok(Session {
            _local: local,
            workers,
            info,
            hash,
            bundle,
        })
    }
}

impl Session {
    /// SPPM or PPM on these workers from fresh statistics, with no
    /// checkpoint and no joining workers; `on_iteration` as in
    /// [`crate::sppm::run::run`].
    pub async fn progressive(
        &self,
        s: &crate::sppm::run::ProgressiveSettings,
        on_iteration: impl FnMut(
            &crate::sppm::Regions,
            std::time::Duration,
            usize,
            &crate::sppm::run::IterationCost,
        ) -> bool,
    ) -> Result<(), RenderError> {
        let persist = crate::sppm::run::Persistence {
            joined: None,
            scene: (std::sync::Arc::new(self.bundle.clone()), self.hash),
            checkpoint: None,
            identity: crate::checkpoint::Identity::of(self.hash, s),
            stop: std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
        };
        let regions = crate::sppm::Regions::new(s.width, s.height, s.initial_radius, s.alpha);
        crate::sppm::run::run(
            self.workers.clone(),
            self.hash,
            s,
            regions,
            &persist,
            on_iteration,
        )
        .await?;
        Ok(())
    }
}

/// The least-squares slope of log y against log x: the convergence rate
/// of an error that falls as x^slope. `None` for fewer than two points or
/// points at one x.
pub fn log_log_slope(points: &[(f64, f64)]) -> Option<f64> {
    let p: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if p.len() < 2 {
        return None;
    }
    let n = p.len() as f64;
    let (mx, my) = (
        p.iter().map(|q| q.0).sum::<f64>() / n,
        p.iter().map(|q| q.1).sum::<f64>() / n,
    );
    let sxx: f64 = p.iter().map(|q| (q.0 - mx).powi(2)).sum();
    let sxy: f64 = p.iter().map(|q| (q.0 - mx) * (q.1 - my)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_slope_of_a_power_law_is_its_exponent() {
        let pts: Vec<(f64, f64)> = (1..20)
            .map(|i| (i as f64, 3.0 * (i as f64).powf(-0.5)))
            .collect();
        assert!((log_log_slope(&pts).unwrap() + 0.5).abs() < 1e-12);
        let third: Vec<(f64, f64)> = [0.1, 1.0, 10.0, 100.0]
            .iter()
            .map(|&t| (t, 0.2 * f64::powf(t, -1.0 / 3.0)))
            .collect();
        assert!((log_log_slope(&third).unwrap() + 1.0 / 3.0).abs() < 1e-12);
        assert_eq!(log_log_slope(&[(1.0, 1.0)]), None);
        assert_eq!(log_log_slope(&[(2.0, 1.0), (2.0, 3.0)]), None);
        // Zero or negative values cannot be on a log scale: left out.
        assert!(log_log_slope(&[(1.0, 1.0), (2.0, 0.5), (3.0, 0.0)]).unwrap() < 0.0);
    }
}
