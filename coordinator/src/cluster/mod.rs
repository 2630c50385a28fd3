//! The only code that talks to workers. The integrators' halves (`sppm`,
//! `pm`, `pt`) say what to ask and how to merge; everything about who
//! answers lives here:
//!
//! - [`connect`]: spawning local `sppm-worker` processes, connecting,
//!   greeting, the token and TLS, loading the scene.
//! - [`join`]: the `Coordinator` service that workers join a render through.
//! - [`jobs`]: one queue of jobs (tiles, photon batches, record tiles) for
//!   whichever worker is free, with deadlines, backups of stragglers and
//!   first-result-wins; `straggler` its rule for when a backup copy may
//!   start.
//! - [`traffic`]: every connection's bytes, counted on its socket.
//!
//! [`Cluster`] holds the workers of one render and applies the same rules
//! to every kind of call:
//!
//! - **Deadline**: fixed (`--deadline`), or 10 x the slowest call of the
//!   same kind so far, at least [`Deadline::floor`], and
//!   [`Deadline::initial`] before any has ended.
//! - **Probation**: a worker that misses a deadline is late, not broken: it
//!   sits out until its outstanding call ends (that answer is dropped),
//!   then comes back.
//! - **Rest**: a worker whose call fails with a fault that may pass (the
//!   network, a restart) rests 1, 2, 4, 8 s and is then given the scene
//!   again; after [`rest::STRIKES`] failures in a row, or one fault that
//!   shows it wrong (a garbage answer, a refusal of what others took, a
//!   scene info no scene has), it is retired for the render.
//! - **Retry**: a job whose worker failed or is late goes back to the queue
//!   for another; a broadcast whose shares depend on the worker count is
//!   repeated with the workers that are left, so every share is counted
//!   exactly once.
//! - **Backup**: when the queue is empty, idle workers take copies of jobs
//!   that have run 1.5 x the median job; the first valid result wins and
//!   the other copies out on workers in good standing are cancelled.
//! - **Joining**: workers that joined are given the scene and taken in by
//!   [`Cluster::refresh`], between iterations.

mod broadcast;
mod causes;
pub mod connect;
pub mod jobs;
pub mod join;
mod policy;
mod rest;
mod start;
mod straggler;
pub mod traffic;
pub mod tree;

pub use broadcast::Requests;
pub use connect::{Client, ConnectError, Credentials, LocalWorkers, Token, WorkerConn};
pub use policy::{ClusterError, Deadline, Done, Fault, Share, WorkerStats};

use sppm_proto::pb;
use std::collections::HashMap;
use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

/// A late worker and the flag its outstanding call raises when it ends.
struct Late {
    conn: WorkerConn,
    ended: Arc<AtomicBool>,
}

/// How long [`Cluster::refresh`] waits for joined workers to load the
/// scene before the iteration goes on without them.
const JOIN_WAIT: Duration = Duration::from_secs(2);

/// A worker loading the scene in a task of its own, and what it answered.
type Loading = tokio::task::JoinHandle<(WorkerConn, Result<pb::SceneInfo, ConnectError>)>;

/// The workers of one render and the rules for calling them.
pub struct Cluster {
    live: Vec<WorkerConn>,
    probation: Vec<Late>,
    /// Workers whose call failed, resting before they are tried again.
    resting: Vec<rest::Resting>,
    /// Per worker, its failures since it last did a job.
    strikes: HashMap<String, u32>,
    /// The scene as the workers first described it: a joiner that says
    /// otherwise is not taken in.
    info: pb::SceneInfo,
    stats: Vec<WorkerStats>,
    joined: Option<join::Joined>,
    /// Joined workers loading the scene, in the background: one that
    /// stops answering after its Hello stalled the whole render.
    loading: Vec<(String, Loading)>,
    scene: Arc<pb::SceneBundle>,
    scene_hash: [u8; 32],
    deadline: Deadline,
    /// Per kind of call, the slowest that has ended: the adaptive deadline.
    slowest: HashMap<&'static str, Duration>,
    /// Every connection's counter, also of workers no longer live.
    wires: Vec<Arc<traffic::Wire>>,
    /// Whether workers can call each other (relays of an aggregation
    /// tree): not over TLS, which a relay does not speak as a client.
    relays: bool,
    _local: Option<LocalWorkers>,
}

/// Where a render's workers come from.
pub struct Setup {
    /// Spawn this many local workers with this many threads each, with
    /// this token; or else connect to `connect`.
    pub local: Option<(u32, u32, String)>,
    /// The local workers are replay workers instead, a load generator
    /// whose partials sum this many photons (`sppm bench scaling --replay`).
    pub replay: Option<u32>,
    pub connect: Vec<String>,
    /// What remote workers (named or joining) are shown.
    pub remote: Credentials,
    /// Workers that join the render, when it listens for them.
    pub joined: Option<join::Joined>,
    pub deadline: Deadline,
}

impl Cluster {
    /// Starts or reaches the workers of `setup` and gives each the scene;
    /// with none and a listener, waits for the first to join (`waiting`
    /// is told first). Returns the scene's info from the first worker.
    pub async fn start(
        setup: Setup,
        scene: pb::SceneBundle,
        waiting: impl FnOnce(),
    ) -> Result<(Cluster, pb::SceneInfo), ClusterError> {
        let scene_hash = scene.content_hash();
        let (local, addrs, creds) = match setup.local {
            Some((n, threads, secret)) => {
                let (local, addrs) = match setup.replay {
                    Some(photons) => connect::spawn_replay(n, photons, &secret).await?,
                    None => connect::spawn_local(n, threads, &secret).await?,
                };
                let creds = Credentials {
                    token: Token::new(Some(&secret))?,
                    tls: None,
                };
                (Some(local), addrs, creds)
            }
            None => (None, setup.connect, setup.remote),
        };
        let relays = creds.tls.is_none();
        let mut workers = start::connect_all(&addrs, &creds).await?;
        if workers.is_empty()
            && let Some(j) = &setup.joined
        {
            waiting();
            j.wait().await;
            workers = j.take();
        }
        let (workers, info) = start::load_everywhere(workers, &scene, &scene_hash).await?;
        let cluster = Cluster {
            stats: workers.iter().map(|w| WorkerStats::new(&w.addr)).collect(),
            wires: workers.iter().map(|w| w.wire.clone()).collect(),
            live: workers,
            probation: Vec::new(),
            resting: Vec::new(),
            strikes: HashMap::new(),
            info: info.clone(),
            joined: setup.joined,
            loading: Vec::new(),
            scene: Arc::new(scene),
            scene_hash,
            deadline: setup.deadline,
            slowest: HashMap::new(),
            relays,
            _local: local,
        };
        Ok((cluster, info))
    }

    /// The scene's content hash, as every request names it.
    pub fn scene_hash(&self) -> [u8; 32] {
        self.scene_hash
    }

    /// Workers taking work now.
    pub fn live(&self) -> usize {
        self.live.len()
    }

    /// The live workers' addresses in worker order, as each other can
    /// call them, if they can (not over TLS).
    pub fn relay_addrs(&self) -> Option<Vec<String>> {
        self.relays
            .then(|| self.live.iter().map(|w| w.addr.clone()).collect())
    }

    /// The live workers' addresses, in the order of their broadcast shares.
    pub fn live_addrs(&self) -> Vec<String> {
        self.live.iter().map(|w| w.addr.clone()).collect()
    }

    /// Per-worker accounting, in the order the workers came.
    pub fn stats(&self) -> Vec<WorkerStats> {
        self.stats.clone()
    }

    /// (sent, received) bytes on every worker socket so far.
    pub fn traffic(&self) -> (u64, u64) {
        self.wires
            .iter()
            .map(|w| w.totals())
            .fold((0, 0), |a, b| (a.0 + b.0, a.1 + b.1))
    }

    /// Whether workers can join (the render listens for them).
    pub fn listening(&self) -> bool {
        self.joined.is_some()
    }

    /// Takes no more workers: a listener refuses joins from now on, and
    /// its health service says NOT_SERVING.
    pub async fn stop_listening(&self) {
        if let Some(j) = &self.joined {
            j.close().await;
        }
    }

    /// Resolves when a worker has joined (never, without a listener).
    pub async fn joining(&self) {
        match &self.joined {
            Some(j) => j.wait().await,
            None => std::future::pending().await,
        }
    }

    /// The deadline a call of `kind` gets now.
    pub fn limit(&self, kind: &str) -> Duration {
        self.deadline.limit(self.slowest.get(kind).copied())
    }

    /// [`Cluster::limit`] in ms, as a request's `deadline_ms` says it.
    pub fn limit_ms(&self, kind: &str) -> u32 {
        self.limit(kind).as_millis().min(u32::MAX as u128) as u32
    }

    /// Workers a relay left out (their partial was not back within its
    /// share of the deadline): on probation like a late worker, so that
    /// their photons, traced again, go to others; back once they answer a
    /// `Hello`.
    pub fn put_on_probation(&mut self, addrs: &[String]) {
        for addr in addrs {
            let Some(i) = self.live.iter().position(|w| &w.addr == addr) else {
                continue;
            };
            let conn = self.live.remove(i);
            self.stats_of(addr).late += 1;
            let ended = Arc::new(AtomicBool::new(false));
            let (flag, mut client) = (ended.clone(), conn.plain.clone());
            tokio::spawn(async move {
                if client.hello(pb::HelloRequest {}).await.is_ok() {
                    flag.store(true, Ordering::SeqCst);
                }
            });
            tracing::warn!(worker = %addr, "a relay left this worker out; on probation until it answers");
            self.probation.push(Late { conn, ended });
        }
    }

    fn stats_of(&mut self, addr: &str) -> &mut WorkerStats {
        if let Some(i) = self.stats.iter().position(|s| s.addr == addr) {
            return &mut self.stats[i];
        }
        self.stats.push(WorkerStats::new(addr));
        self.stats.last_mut().expect("just pushed")
    }

    /// Between iterations: late workers whose call has ended come back
    /// (their answer was dropped); workers that joined get the scene and
    /// are taken in.
    pub async fn refresh(&mut self) {
        let mut waiting = Vec::new();
        for late in std::mem::take(&mut self.probation) {
            if late.ended.load(Ordering::SeqCst) {
                self.stats_of(&late.conn.addr).dropped += 1;
                tracing::info!(worker = %late.conn.addr, "late worker answered (answer dropped); back at work");
                self.live.push(late.conn);
            } else {
                waiting.push(late);
            }
        }
        self.probation = waiting;
        let now = tokio::time::Instant::now();
        let (rested, resting) = std::mem::take(&mut self.resting)
            .into_iter()
            .partition(|r| r.until <= now);
        self.resting = resting;
        let rested = rested.into_iter().map(|r: rest::Resting| {
            tracing::info!(worker = %r.conn.addr, "rested; trying it again");
            r.conn
        });
        let joined = self.joined.as_ref().map(|j| j.take()).unwrap_or_default();
        let waited = self.loading.len();
        for mut w in joined.into_iter().chain(rested) {
            // A worker that joins twice (or joins while it rests) is taken
            // in once.
            if self.knows(&w.addr) {
                tracing::info!(worker = %w.addr, "joined again; already in the render");
                continue;
            }
            let (scene, hash) = (self.scene.clone(), self.scene_hash);
            let addr = w.addr.clone();
            self.loading.push((
                addr,
                tokio::spawn(async move {
                    let loaded = connect::load_scene(&mut w, &scene, &hash).await;
                    (w, loaded)
                }),
            ));
        }
        // A joiner that loads at once (the usual case: a small scene, or
        // one it has cached) takes work this iteration; one that is slow
        // or stuck costs this wait once, and is then only looked at.
        let now = tokio::time::Instant::now();
        for (i, (addr, mut load)) in std::mem::take(&mut self.loading).into_iter().enumerate() {
            let until = if i < waited { now } else { now + JOIN_WAIT };
            match tokio::time::timeout_at(until, &mut load).await {
                Err(_) => self.loading.push((addr, load)),
                Ok(Ok((w, Ok(info)))) if !connect::same_scene(&info, &self.info) => {
                    self.stats_of(&w.addr).failures += 1;
                    tracing::warn!(worker = %w.addr, "its scene info differs from the render's; not taken in");
                }
                Ok(Ok((w, Ok(_)))) => {
                    self.stats_of(&w.addr);
                    if !self.wires.iter().any(|x| Arc::ptr_eq(x, &w.wire)) {
                        self.wires.push(w.wire.clone());
                    }
                    self.live.push(w);
                }
                Ok(Ok((w, Err(e)))) => {
                    tracing::warn!(worker = %w.addr, error = %e, "a worker could not load the scene");
                    self.stats_of(&w.addr).failures += 1;
                    let code = match e {
                        ConnectError::Scene(_) => tonic::Code::InvalidArgument,
                        _ => tonic::Code::Unavailable,
                    };
                    self.fail(
                        w,
                        &Fault {
                            code,
                            message: e.to_string(),
                        },
                    );
                }
                Ok(Err(e)) => tracing::warn!(error = %e, "loading a joining worker's scene failed"),
            }
        }
    }

    /// A worker whose call failed with `fault` (counted by the caller):
    /// resting, or retired if the fault shows it wrong or it has failed
    /// [`rest::STRIKES`] times in a row.
    fn fail(&mut self, conn: WorkerConn, fault: &Fault) {
        let strike = self.strikes.entry(conn.addr.clone()).or_insert(0);
        *strike += 1;
        match rest::backoff(*strike).filter(|_| fault.may_pass()) {
            Some(rest) => {
                tracing::warn!(worker = %conn.addr, seconds = rest.as_secs_f64(), message = %fault.message, "worker failed; resting before it is tried again");
                self.resting.push(rest::Resting {
                    conn,
                    until: tokio::time::Instant::now() + rest,
                });
            }
            None => {
                tracing::warn!(worker = %conn.addr, message = %fault.message, "worker retired for the render");
                eprintln!("sppm: worker {} retired: {}", conn.addr, fault.message);
            }
        }
    }

    /// Whether more workers may come: joiners, or workers resting or
    /// loading the scene.
    pub fn may_grow(&self) -> bool {
        self.listening() || self.next_rested().is_some()
    }

    /// [`Cluster::refresh`], and with no worker live, first a wait for
    /// one: a resting worker's next try, or a joiner.
    pub async fn take_newcomers(&mut self) {
        loop {
            self.refresh().await;
            if self.live() > 0 {
                return;
            }
            match self.next_rested() {
                Some(due) => tokio::time::sleep_until(due).await,
                None if self.listening() => self.joining().await,
                None => return,
            }
        }
    }

    /// Whether a worker of this address is in the render: live, late,
    /// resting or loading the scene.
    fn knows(&self, addr: &str) -> bool {
        self.live.iter().any(|w| w.addr == addr)
            || self.probation.iter().any(|l| l.conn.addr == addr)
            || self.resting.iter().any(|r| r.conn.addr == addr)
            || self.loading.iter().any(|(a, _)| a == addr)
    }

    /// Whether some worker is on probation: late, its call still out.
    pub fn on_probation(&self) -> bool {
        !self.probation.is_empty()
    }

    /// Resolves once a worker on probation has ended its late call (and
    /// [`Cluster::refresh`] would take it back); never, with none.
    pub async fn probation_ends(&self) {
        if self.probation.is_empty() {
            return std::future::pending().await;
        }
        while !self
            .probation
            .iter()
            .any(|l| l.ended.load(Ordering::SeqCst))
        {
            tokio::time::sleep(Duration::from_millis(20)).await;
        }
    }

    /// When a worker not live now may be: the first resting worker's
    /// next try, or a join wait from now while a worker is still loading
    /// the scene.
    pub fn next_rested(&self) -> Option<tokio::time::Instant> {
        let loading = (!self.loading.is_empty()).then(|| tokio::time::Instant::now() + JOIN_WAIT);
        self.resting.iter().map(|r| r.until).chain(loading).min()
    }

    /// Every job of `jobs` done once, on whichever worker is free (see
    /// [`jobs::run`]); outputs in job order, and the workers' own seconds.
    /// Afterwards a failed worker is retired and a late one on probation.
    pub async fn run_jobs<J, O, F, Fut>(
        &mut self,
        kind: &'static str,
        jobs: Vec<J>,
        call: F,
        progress: Arc<dyn Fn(u64) + Send + Sync>,
    ) -> Result<(Vec<O>, f64), ClusterError>
    where
        J: Clone + Send + 'static,
        O: Send + 'static,
        F: Fn(Client, J) -> Fut + Send + Sync + 'static,
        Fut: Future<Output = Result<Done<O>, Fault>> + Send + 'static,
    {
        let policy = jobs::Policy {
            deadline: self.deadline,
            slowest: self.slowest.get(kind).copied(),
        };
        let result = jobs::run(&self.live, jobs, call, progress, policy).await;
        let outcome = match result {
            Ok(o) => o,
            Err(e) => {
                // Every worker failed: none is left for this render.
                self.live.clear();
                return Err(e);
            }
        };
        if let Some(s) = outcome.slowest {
            self.slowest.insert(kind, s);
        }
        let busy = outcome.workers.iter().map(|(st, _)| st.seconds).sum();
        let mut alive = Vec::new();
        for (conn, (st, health)) in std::mem::take(&mut self.live)
            .into_iter()
            .zip(outcome.workers)
        {
            self.stats_of(&st.addr).add(&st);
            match health {
                jobs::Health::Good => {
                    if st.jobs > 0 {
                        self.strikes.remove(&conn.addr);
                    }
                    alive.push(conn)
                }
                jobs::Health::Late(ended) => self.probation.push(Late { conn, ended }),
                jobs::Health::Failed(fault) => self.fail(conn, &fault),
            }
        }
        self.live = alive;
        Ok((outcome.outputs, busy))
    }
}
