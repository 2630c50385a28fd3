//! Handing jobs (tiles, photon batches) from one queue to whichever worker
//! is free, like a well-run task scheduler:
//!
//! - a job that fails, or whose worker misses its deadline, goes back to
//!   the queue for another worker; a worker whose call failed is retired;
//! - when the queue is empty, idle workers take backup copies of jobs still
//!   running elsewhere (stragglers);
//! - the first valid result of a job wins and later ones are dropped, so
//!   nothing is merged twice and nothing is lost;
//! - results come back in job order, so whatever merges them never depends
//!   on who answered first.

use crate::pool::{Client, WorkerConn};
use futures::StreamExt;
use futures::stream::FuturesUnordered;
use std::collections::VecDeque;
use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Why one call failed.
#[derive(Clone, Debug)]
pub struct Fault {
    pub code: tonic::Code,
    pub message: String,
}

impl From<tonic::Status> for Fault {
    fn from(s: tonic::Status) -> Self {
        Fault {
            code: s.code(),
            message: s.message().to_string(),
        }
    }
}

/// A job's result and what it cost: (output, samples or photons, worker seconds).
pub type Done<O> = (O, u64, f64);

#[derive(Debug, thiserror::Error)]
pub enum ScheduleError {
    #[error("every worker failed; the last said: {0}")]
    NoWorkers(String),
    #[error("the workers refused the request: {0}")]
    Refused(String),
}

/// Per-worker accounting for the summary.
#[derive(Clone, Debug, Default)]
pub struct WorkerStats {
    pub addr: String,
    pub jobs: u64,
    pub samples: u64,
    pub seconds: f64,
    /// Calls that failed (the worker was retired).
    pub failures: u64,
    /// Deadlines missed (the job went to another worker).
    pub late: u64,
    /// Results that came after another copy had won, dropped.
    pub dropped: u64,
    /// Backup copies of other workers' stragglers taken.
    pub backups: u64,
}

impl WorkerStats {
    pub fn new(addr: &str) -> WorkerStats {
        WorkerStats {
            addr: addr.to_string(),
            ..Default::default()
        }
    }

    pub fn add(&mut self, o: &WorkerStats) {
        self.jobs += o.jobs;
        self.samples += o.samples;
        self.seconds += o.seconds;
        self.failures += o.failures;
        self.late += o.late;
        self.dropped += o.dropped;
        self.backups += o.backups;
    }
}

/// How a worker ended a run of jobs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Health {
    /// Answered everything it was given.
    Good,
    /// Still had a call out past its deadline when the jobs were done.
    Late,
    /// A call failed or returned garbage.
    Failed,
}

/// Deadlines: a fixed one, or adaptive (10 x the slowest job done so far,
/// at least `floor`, and `initial` before any job is done).
#[derive(Clone, Copy, Debug)]
pub struct Deadline {
    pub fixed: Option<Duration>,
    pub initial: Duration,
    pub floor: Duration,
}

impl Default for Deadline {
    fn default() -> Self {
        Deadline {
            fixed: None,
            initial: Duration::from_secs(300),
            floor: Duration::from_secs(2),
        }
    }
}

impl Deadline {
    fn current(&self, slowest: Option<Duration>) -> Duration {
        self.fixed
            .unwrap_or_else(|| slowest.map_or(self.initial, |s| (s * 10).max(self.floor)))
    }
}

fn median(d: &[Duration]) -> Option<Duration> {
    let mut v = d.to_vec();
    v.sort();
    v.get(v.len() / 2).copied()
}

#[derive(Clone, Copy, Debug)]
enum State {
    Idle,
    Busy {
        job: usize,
        since: Instant,
        late: bool,
    },
    Retired,
}

/// What a run of jobs gives back.
pub struct RunOutcome<O> {
    /// In job order.
    pub outputs: Vec<O>,
    /// Each worker's stats and health, in the order given.
    pub workers: Vec<(WorkerStats, Health)>,
    /// For each late worker, a flag raised when its outstanding call ends.
    pub late: Vec<Option<Arc<AtomicBool>>>,
}

/// Runs every job on `workers`; `call` does one job on one worker.
pub async fn run<J, O, F, Fut>(
    workers: &[WorkerConn],
    jobs: Vec<J>,
    call: F,
    progress: Arc<dyn Fn(u64) + Send + Sync>,
    deadline: Deadline,
) -> Result<RunOutcome<O>, ScheduleError>
where
    J: Clone + Send + 'static,
    O: Send + 'static,
    F: Fn(Client, J) -> Fut + Send + Sync + 'static,
    Fut: Future<Output = Result<Done<O>, Fault>> + Send + 'static,
{
    let total = jobs.len();
    let call = Arc::new(call);
    let mut queue: VecDeque<usize> = (0..total).collect();
    let mut running = vec![0u32; total];
    let mut outputs: Vec<Option<O>> = (0..total).map(|_| None).collect();
    let mut done = 0usize;
    let mut state = vec![State::Idle; workers.len()];
    let mut health = vec![Health::Good; workers.len()];
    let mut stats: Vec<WorkerStats> = workers.iter().map(|w| WorkerStats::new(&w.addr)).collect();
    let mut slowest: Option<Duration> = None;
    let mut durations: Vec<Duration> = Vec::new();
    let mut last_fault: Option<Fault> = None;
    let mut calls = FuturesUnordered::new();
    let mut finished: Vec<Arc<AtomicBool>> = (0..workers.len())
        .map(|_| Arc::new(AtomicBool::new(true)))
        .collect();

    while done < total {
        // Give every idle worker a queued job, or else a backup copy of a
        // straggler: the longest-running job with one copy out, once it has
        // run 1.5 x the median time of the jobs done so far.
        let straggling = median(&durations).map(|m| m.mul_f64(1.5));
        for w in 0..workers.len() {
            if !matches!(state[w], State::Idle) {
                continue;
            }
            let job = match queue.pop_front() {
                Some(j) => Some(j),
                None => straggling.and_then(|limit| {
                    state
                        .iter()
                        .filter_map(|s| match *s {
                            State::Busy { job, since, .. }
                                if outputs[job].is_none()
                                    && running[job] == 1
                                    && since.elapsed() > limit =>
                            {
                                Some((since, job))
                            }
                            _ => None,
                        })
                        .min()
                        .map(|(_, job)| job)
                        .inspect(|_| stats[w].backups += 1)
                }),
            };
            let Some(j) = job else { break };
            running[j] += 1;
            state[w] = State::Busy {
                job: j,
                since: Instant::now(),
                late: false,
            };
            let (call, client, input) = (call.clone(), workers[w].client.clone(), jobs[j].clone());
            let started = Instant::now();
            // A task of its own: a late call runs on when we stop waiting for
            // it, and its result is dropped.
            let flag = Arc::new(AtomicBool::new(false));
            finished[w] = flag.clone();
            calls.push(tokio::spawn(async move {
                let r = call(client, input).await;
                flag.store(true, Ordering::SeqCst);
                (w, j, started.elapsed(), r)
            }));
        }
        if calls.is_empty() {
            return Err(match last_fault {
                Some(f) if f.code == tonic::Code::InvalidArgument => {
                    ScheduleError::Refused(f.message)
                }
                Some(f) => ScheduleError::NoWorkers(f.message),
                None => ScheduleError::NoWorkers("no worker was available".into()),
            });
        }
        let limit = deadline.current(slowest);
        tokio::select! {
            Some(joined) = calls.next() => {
                let Ok((w, j, queued, result)) = joined else { continue };
                running[j] -= 1;
                let took = match state[w] {
                    State::Busy { since, .. } => since.elapsed(),
                    _ => queued,
                };
                match result {
                    Ok((out, samples, seconds)) => {
                        state[w] = State::Idle;
                        if health[w] == Health::Late {
                            health[w] = Health::Good;
                        }
                        if outputs[j].is_none() {
                            outputs[j] = Some(out);
                            done += 1;
                            stats[w].jobs += 1;
                            stats[w].samples += samples;
                            stats[w].seconds += seconds;
                            slowest = Some(slowest.map_or(took, |s| s.max(took)));
                            durations.push(took);
                            progress(samples);
                        } else {
                            stats[w].dropped += 1;
                        }
                    }
                    Err(fault) => {
                        state[w] = State::Retired;
                        health[w] = Health::Failed;
                        stats[w].failures += 1;
                        tracing::warn!(worker = %workers[w].addr, message = %fault.message, "worker failed; its job goes to another");
                        if outputs[j].is_none() && running[j] == 0 && !queue.contains(&j) {
                            queue.push_front(j);
                        }
                        last_fault = Some(Fault { message: format!("worker {}: {}", workers[w].addr, fault.message), ..fault });
                    }
                }
            }
            _ = tokio::time::sleep(Duration::from_millis(20)) => {
                for w in 0..workers.len() {
                    if let State::Busy { job, since, late: false } = state[w]
                        && since.elapsed() > limit
                    {
                        state[w] = State::Busy { job, since, late: true };
                        health[w] = Health::Late;
                        stats[w].late += 1;
                        tracing::warn!(worker = %workers[w].addr, seconds = limit.as_secs_f64(), "worker missed its deadline; its job goes to another");
                        if outputs[job].is_none() && !queue.contains(&job) {
                            queue.push_front(job);
                        }
                    }
                }
            }
        }
    }
    let outputs = outputs
        .into_iter()
        .map(|o| o.expect("every job done"))
        .collect();
    // A late worker's call is still out: its flag tells when it has
    // answered (and been dropped), so the caller can take it back then.
    let late = (0..workers.len())
        .map(|w| (health[w] == Health::Late).then(|| finished[w].clone()))
        .collect();
    Ok(RunOutcome {
        outputs,
        workers: stats.into_iter().zip(health).collect(),
        late,
    })
}
