//! `sppm bench`: how soon each integrator reaches a given error
//! ([`accuracy`]), what each added worker buys in photons per second
//! ([`scaling`]) and in time to a given error ([`time_to_error`]). Both
//! drive real local worker processes over gRPC, as `sppm render` does;
//! [`model`] builds larger clusters from what they measured; [`plot`]
//! draws the accuracy figure, [`table`] reads and writes the CSVs,
//! [`report`] prints the tables and writes the files.

pub mod accuracy;
pub mod error_model;
pub mod model;
pub mod plot;
pub mod report;
pub mod scaling;
pub mod table;
pub mod time_to_error;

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

    /// `workers` for one count of a benchmark: local ones of `threads`
    /// threads (or replay workers), or the first `workers` of `running`.
    pub async fn for_count(
        scene: &std::path::Path,
        workers: u32,
        threads: u32,
        replay: Option<u32>,
        running: &crate::cli::RunningWorkers,
    ) -> Result<Session, BenchError> {
        if running.connect.is_empty() {
            return Session::start(scene, workers, threads, replay).await;
        }
        let Some(addrs) = running.connect.get(..workers as usize) else {
            return Err(BenchError::Usage(format!(
                "--workers {workers}: only {} --connect addresses",
                running.connect.len()
            )));
        };
        Session::connect(scene, addrs, running.token.as_deref()).await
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
        let regions = s.fresh_regions();
        crate::sppm::run::run(&mut self.cluster, s, regions, &persist, on_iteration).await?;
        Ok(())
    }
}
