//! Handing jobs (tiles, photon batches) from one queue to whichever worker
//! is free, like a well-run task scheduler:
//!
//! - a job that fails, or whose worker misses its deadline, goes back to
//!   the queue for another worker; a worker whose call failed takes no
//!   more jobs of the run (the cluster rests or retires it);
//! - when the queue is empty, idle workers take backup copies of jobs still
//!   running elsewhere (stragglers), timed on the workers' clock (see
//!   `straggler::straggler_limit`), once no answer has come in for as long;
//! - the first valid result of a job wins: other copies still out on
//!   workers in good standing are cancelled at once (so a worker spends no
//!   more time on them, and a photon batch is not added to its partial),
//!   and any later answer is dropped, so nothing is merged twice and
//!   nothing is lost;
//! - results come back in job order, so whatever merges them never depends
//!   on who answered first;
//! - each worker has [`CALLS_PER_WORKER`] calls out at once, so that it
//!   traces the next job while the last one's answer crosses the wire and
//!   is decoded.
//!
//! Step 3 of an SPPM/PPM iteration: the photon jobs (and the tiles of pt and pm) (docs/design.md, "The iteration, step by step").

use super::connect::{Client, WorkerConn};
use super::policy::{ClusterError, Deadline, Done, Fault, WorkerStats};
use super::straggler::straggler_limit;
use futures::StreamExt;
use futures::stream::FuturesUnordered;
use std::collections::VecDeque;
use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Calls out at once to each worker. With one, a worker idles while its
/// answer is encoded, sent and decoded (measured at 512 x 512: a worker's
/// own time was some 55% of the wall time); a second call keeps it
/// tracing. The slots of a worker share its connection, its stats and its
/// health: one failed call retires them all.
pub const CALLS_PER_WORKER: usize = 2;

/// How a worker ended a run of jobs.
#[derive(Clone, Debug)]
pub enum Health {
    /// Answered everything it was given.
    Good,
    /// Still had a call out past its deadline when the jobs were done; the
    /// flag is raised when that call ends.
    Late(Arc<AtomicBool>),
    /// A call failed or returned garbage: the first such fault.
    Failed(Fault),
}

/// The deadline of a run: the policy, and the slowest job of this kind
/// before the run.
#[derive(Clone, Copy, Debug)]
pub struct Policy {
    pub deadline: Deadline,
    pub slowest: Option<Duration>,
}

/// What the run thinks of a worker so far.
#[derive(Clone, Debug)]
enum Mark {
    Good,
    Late,
    /// With the first fault: its other call failing with it is the same.
    Failed(Fault),
}

impl Mark {
    fn failed(&self) -> bool {
        matches!(self, Mark::Failed(_))
    }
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
    /// The slowest job of the run and before it (for the next deadline).
    pub slowest: Option<Duration>,
}

/// Runs every job on `workers`; `call` does one job on one worker.
pub async fn run<J, O, F, Fut>(
    workers: &[WorkerConn],
    jobs: Vec<J>,
    call: F,
    progress: Arc<dyn Fn(u64) + Send + Sync>,
    policy: Policy,
) -> Result<RunOutcome<O>, ClusterError>
where
    J: Clone + Send + 'static,
    O: Send + 'static,
    F: Fn(Client, J) -> Fut + Send + Sync + 'static,
    Fut: Future<Output = Result<Done<O>, Fault>> + Send + 'static,
{
    let call = Arc::new(call);
    let mut run = Schedule::new(workers, jobs.len(), policy.slowest);
    let mut calls = FuturesUnordered::new();
    while run.done < jobs.len() {
        // Not worked out until the queue is empty, and then once a pass
        // (see `Schedule::next_job`).
        let mut straggling: Option<Option<Duration>> = None;
        // Slots in the order first of every worker, then second ones, so
        // that jobs spread over the workers before any has two.
        for k in (0..CALLS_PER_WORKER)
            .flat_map(|c| (0..workers.len()).map(move |w| w * CALLS_PER_WORKER + c))
        {
            if !run.takes_jobs(k) {
                continue;
            }
            let Some(j) = run.next_job(k, &mut straggling) else {
                break;
            };
            let flag = run.start(k, j);
            // A job's request is a few dozen bytes: sent as it is (zstd
            // would set up a context for each, 0.1 ms of our CPU a job).
            let (call, client, input) = (
                call.clone(),
                workers[owner(k)].plain.clone(),
                jobs[j].clone(),
            );
            let started = Instant::now();
            // A task of its own: a late call runs on when we stop waiting for
            // it, and its result is dropped.
            let task = tokio::spawn(async move {
                let r = call(client, input).await;
                flag.store(true, Ordering::SeqCst);
                (k, j, started.elapsed(), r)
            });
            run.aborts[k] = Some(task.abort_handle());
            calls.push(task);
        }
        if calls.is_empty() {
            return Err(run.no_worker_left());
        }
        let limit = policy.deadline.limit(run.slowest);
        tokio::select! {
            Some(joined) = calls.next() => {
                let Ok((k, j, queued, result)) = joined else { continue };
                run.answered(k, j, queued, result, progress.as_ref());
            }
            _ = tokio::time::sleep(Duration::from_millis(20)) => run.check_deadlines(limit),
        }
    }
    Ok(run.finish())
}

/// The slot k belongs to worker k / CALLS_PER_WORKER.
fn owner(k: usize) -> usize {
    k / CALLS_PER_WORKER
}

/// The book of one run: what is queued, what runs where, what is done, and
/// what the run thinks of each worker.
struct Schedule<'a, O> {
    workers: &'a [WorkerConn],
    queue: VecDeque<usize>,
    /// Per job: the copies out on workers, and the first valid answer.
    running: Vec<u32>,
    outputs: Vec<Option<O>>,
    done: usize,
    /// Per slot.
    state: Vec<State>,
    /// Per worker.
    health: Vec<Mark>,
    stats: Vec<WorkerStats>,
    slowest: Option<Duration>,
    /// Per job done: our wall time, the worker's own seconds.
    durations: Vec<(Duration, f64)>,
    last_answer: Instant,
    last_fault: Option<Fault>,
    /// Per worker: the flag of its late call, raised when that call ends.
    finished: Vec<Arc<AtomicBool>>,
    /// Per slot: the flag raised when its call ends, and how to cancel it.
    flags: Vec<Arc<AtomicBool>>,
    aborts: Vec<Option<tokio::task::AbortHandle>>,
}

impl<'a, O> Schedule<'a, O> {
    fn new(workers: &'a [WorkerConn], total: usize, slowest: Option<Duration>) -> Self {
        let slots = workers.len() * CALLS_PER_WORKER;
        let raised = |n: usize| (0..n).map(|_| Arc::new(AtomicBool::new(true))).collect();
        Schedule {
            workers,
            queue: (0..total).collect(),
            running: vec![0; total],
            outputs: (0..total).map(|_| None).collect(),
            done: 0,
            state: vec![State::Idle; slots],
            health: vec![Mark::Good; workers.len()],
            stats: workers.iter().map(|w| WorkerStats::new(&w.addr)).collect(),
            slowest,
            durations: Vec::new(),
            last_answer: Instant::now(),
            last_fault: None,
            finished: raised(workers.len()),
            flags: raised(slots),
            aborts: (0..slots).map(|_| None).collect(),
        }
    }

    /// An idle slot of a worker in good standing.
    fn takes_jobs(&self, k: usize) -> bool {
        matches!(self.state[k], State::Idle) && matches!(self.health[owner(k)], Mark::Good)
    }

    /// A queued job, or else a backup copy of a straggler: the
    /// longest-running job with one copy out, once it has run past the
    /// straggler limit. Not while answers are still coming in: an answer
    /// waiting in our own queue looks like a straggler from here. The limit
    /// is worked out only once the queue is empty, and once a pass
    /// (`straggling`): it sorts the jobs done, and each answer comes back
    /// here (some 1,000 times an iteration at 256 workers).
    fn next_job(&mut self, k: usize, straggling: &mut Option<Option<Duration>>) -> Option<usize> {
        // A job queued again when its call was late, whose late call then
        // answered, is done: sent again, it would be traced twice (and a
        // worker that holds its photons refuses them, which retired the
        // one worker of a render whose first big jobs passed the initial
        // deadline).
        while let Some(j) = self.queue.pop_front() {
            if self.outputs[j].is_none() {
                return Some(j);
            }
        }
        let w = owner(k);
        let limit = straggling
            .get_or_insert_with(|| {
                straggler_limit(&self.durations).filter(|l| self.last_answer.elapsed() > *l)
            })
            .as_ref()
            .copied()?;
        let job = self
            .state
            .iter()
            .enumerate()
            .filter_map(|(other, s)| match *s {
                // Not a copy of a job this worker runs itself.
                State::Busy { job, since, .. }
                    if owner(other) != w
                        && self.outputs[job].is_none()
                        && self.running[job] == 1
                        && since.elapsed() > limit =>
                {
                    Some((since, job))
                }
                _ => None,
            })
            .min()
            .map(|(_, job)| job)?;
        self.stats[w].backups += 1;
        Some(job)
    }

    /// Marks job `j` as running on slot `k`; the flag returned is raised
    /// when the call ends.
    fn start(&mut self, k: usize, j: usize) -> Arc<AtomicBool> {
        self.running[j] += 1;
        self.state[k] = State::Busy {
            job: j,
            since: Instant::now(),
            late: false,
        };
        let flag = Arc::new(AtomicBool::new(false));
        self.flags[k] = flag.clone();
        flag
    }

    /// Slot `k`'s call of job `j` ended after `queued` (from its start).
    fn answered(
        &mut self,
        k: usize,
        j: usize,
        queued: Duration,
        result: Result<Done<O>, Fault>,
        progress: &(dyn Fn(u64) + Send + Sync),
    ) {
        self.last_answer = Instant::now();
        // A copy cancelled after it had already ended: its slot was freed
        // then (and may run another job now).
        let (current, took) = match self.state[k] {
            State::Busy { job, since, .. } => (job == j, since.elapsed()),
            State::Retired => (true, queued),
            State::Idle => (false, queued),
        };
        if !current {
            return;
        }
        self.running[j] -= 1;
        match result {
            Ok(done) => self.succeeded(k, j, took, done, progress),
            Err(fault) => self.failed(k, j, fault),
        }
    }

    fn succeeded(
        &mut self,
        k: usize,
        j: usize,
        took: Duration,
        (out, samples, seconds): Done<O>,
        progress: &(dyn Fn(u64) + Send + Sync),
    ) {
        let w = owner(k);
        if !matches!(self.state[k], State::Retired) {
            self.state[k] = State::Idle;
        }
        // Back from probation once no call of it is late.
        let still_late = (0..CALLS_PER_WORKER).any(|c| {
            matches!(
                self.state[w * CALLS_PER_WORKER + c],
                State::Busy { late: true, .. }
            )
        });
        if matches!(self.health[w], Mark::Late) && !still_late {
            self.health[w] = Mark::Good;
        }
        if self.outputs[j].is_some() {
            self.stats[w].dropped += 1;
            return;
        }
        self.outputs[j] = Some(out);
        self.done += 1;
        // Cancel the other copies out on workers in good standing. A late
        // copy runs on: its end is what brings its worker back from
        // probation.
        for other in 0..self.state.len() {
            if let State::Busy {
                job, late: false, ..
            } = self.state[other]
                && job == j
                && other != k
                && let Some(a) = self.aborts[other].take()
            {
                a.abort();
                self.running[j] -= 1;
                self.state[other] = State::Idle;
                self.stats[owner(other)].dropped += 1;
            }
        }
        let st = &mut self.stats[w];
        st.jobs += 1;
        st.samples += samples;
        st.seconds += seconds;
        self.slowest = Some(self.slowest.map_or(took, |s| s.max(took)));
        self.durations.push((took, seconds));
        progress(samples);
    }

    fn failed(&mut self, k: usize, j: usize, fault: Fault) {
        let w = owner(k);
        // Every slot of the worker. Its other calls still out end on their
        // own (a valid answer among them still counts), but their jobs go
        // back to the queue now: such a call may never end.
        for c in 0..CALLS_PER_WORKER {
            let other = w * CALLS_PER_WORKER + c;
            if let State::Busy { job, .. } = self.state[other]
                && other != k
                && self.outputs[job].is_none()
                && !self.queue.contains(&job)
            {
                self.queue.push_back(job);
            }
            self.state[other] = State::Retired;
        }
        // Counted once a worker: its other call failing with it is the
        // same fault.
        if !self.health[w].failed() {
            self.stats[w].failures += 1;
            self.health[w] = Mark::Failed(fault.clone());
        }
        let addr = &self.workers[w].addr;
        tracing::warn!(worker = %addr, message = %fault.message, "worker failed; its job goes to another");
        if self.outputs[j].is_none() && self.running[j] == 0 && !self.queue.contains(&j) {
            self.queue.push_front(j);
        }
        self.last_fault = Some(Fault {
            message: format!("worker {addr}: {}", fault.message),
            ..fault
        });
    }

    /// Every call out past `limit` is late: its worker goes on probation
    /// and its job back to the front of the queue.
    fn check_deadlines(&mut self, limit: Duration) {
        for k in 0..self.state.len() {
            let w = owner(k);
            if let State::Busy {
                job,
                since,
                late: false,
            } = self.state[k]
                && since.elapsed() > limit
            {
                self.state[k] = State::Busy {
                    job,
                    since,
                    late: true,
                };
                if !self.health[w].failed() {
                    self.health[w] = Mark::Late;
                }
                self.finished[w] = self.flags[k].clone();
                self.stats[w].late += 1;
                tracing::warn!(worker = %self.workers[w].addr, seconds = limit.as_secs_f64(), "worker missed its deadline; its job goes to another");
                if self.outputs[job].is_none() && !self.queue.contains(&job) {
                    self.queue.push_front(job);
                }
            }
        }
    }

    /// Why no call is out and jobs remain.
    fn no_worker_left(&self) -> ClusterError {
        match &self.last_fault {
            Some(f) if f.refuses_the_request() => ClusterError::Refused(f.message.clone()),
            Some(f) => ClusterError::NoWorkers(f.message.clone()),
            None => ClusterError::NoWorkers("no worker was available".into()),
        }
    }

    fn finish(self) -> RunOutcome<O> {
        let outputs = self
            .outputs
            .into_iter()
            .map(|o| o.expect("every job done"))
            .collect();
        // A late worker's call is still out: its flag tells when it has
        // answered (and been dropped), so the caller can take it back then.
        let workers = self
            .stats
            .into_iter()
            .zip(self.health)
            .zip(self.finished)
            .map(|((st, h), flag)| {
                let h = match h {
                    Mark::Failed(f) => Health::Failed(f),
                    Mark::Late => Health::Late(flag),
                    Mark::Good => Health::Good,
                };
                (st, h)
            })
            .collect();
        RunOutcome {
            outputs,
            workers,
            slowest: self.slowest,
        }
    }
}
