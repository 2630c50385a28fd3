//! `sppm bench`: how soon each integrator reaches a given error
//! ([`accuracy`]), and what each added worker buys ([`scaling`]). Both
//! drive real local worker processes over gRPC, as `sppm render` does;
//! [`model`] builds larger clusters from what they measured; [`plot`]
//! draws the accuracy figure, [`table`] reads and writes the CSVs,
//! [`report`] prints the tables and writes the files.

pub mod accuracy;
pub mod model;
pub mod plot;
pub mod report;
pub mod scaling;
pub mod table;

use crate::cluster::{Cluster, ClusterError, ConnectError, Setup, Token};
use crate::compare::CompareError;
use crate::settings::SettingsError;
use sppm_proto::pb;

/// Why a benchmark failed; each names what was wrong.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error(transparent)]
    Bundle(#[from] sppm_proto::bundle::BundleError),
    #[error(transparent)]
    Cluster(#[from] ClusterError),
    #[error(transparent)]
    Connect(#[from] ConnectError),
    #[error(transparent)]
    Run(#[from] crate::sppm::run::RunError),
    #[error(transparent)]
    Compare(#[from] CompareError),
    #[error(transparent)]
    Settings(#[from] SettingsError),
    #[error(transparent)]
    File(#[from] crate::output::FileError),
    #[error(transparent)]
    Table(#[from] table::TableError),
    #[error(transparent)]
    Plot(#[from] plot::PlotError),
    /// Flags that do not go together.
    #[error("{0}")]
    Usage(String),
}

/// Local workers with the scene loaded.
pub struct Session {
    pub cluster: Cluster,
    pub info: pb::SceneInfo,
}

impl Session {
    /// Spawns `n` workers of `threads` threads each (or `n` replay
    /// workers of `replay` photons, a load generator) and gives them the
    /// scene.
    pub async fn start(
        scene: &std::path::Path,
        n: u32,
        threads: u32,
        replay: Option<u32>,
    ) -> Result<Session, BenchError> {
        let bundle = pb::SceneBundle::from_path(scene)?;
        let setup = Setup {
            local: Some((n, threads, Token::random())),
            replay,
            connect: Vec::new(),
            remote: Default::default(),
            joined: None,
            deadline: Default::default(),
        };
        let (cluster, info) = Cluster::start(setup, bundle, || {}).await?;
        Ok(Session { cluster, info })
    }

    /// Connects to running workers at `addrs` (presenting `token`) and
    /// gives them the scene.
    pub async fn connect(
        scene: &std::path::Path,
        addrs: &[String],
        token: Option<&str>,
    ) -> Result<Session, BenchError> {
        let bundle = pb::SceneBundle::from_path(scene)?;
        let setup = Setup {
            local: None,
            replay: None,
            connect: addrs.to_vec(),
            remote: crate::cluster::Credentials {
                token: Token::new(token)?,
                tls: None,
            },
            joined: None,
            deadline: Default::default(),
        };
        let (cluster, info) = Cluster::start(setup, bundle, || {}).await?;
        Ok(Session { cluster, info })
    }

    /// SPPM or PPM on these workers from fresh statistics, with no
    /// checkpoint; `on_iteration` as in [`crate::sppm::run::run`].
    pub async fn progressive(
        &mut self,
        s: &crate::settings::ProgressiveSettings,
        on_iteration: impl FnMut(
            &crate::sppm::Regions,
            std::time::Duration,
            usize,
            &crate::sppm::run::IterationCost,
        ) -> bool,
    ) -> Result<(), BenchError> {
        let persist = crate::sppm::run::Persistence {
            checkpoint: None,
            identity: crate::sppm::checkpoint::Identity::of(self.cluster.scene_hash(), s),
            stop: std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
            live: None,
        };
        let regions = crate::sppm::Regions::new(
            s.iteration.width,
            s.iteration.height,
            s.first_radius(),
            s.alpha,
        )
        .with_strata(s.strata);
        crate::sppm::run::run(&mut self.cluster, s, regions, &persist, on_iteration).await?;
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
