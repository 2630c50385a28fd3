//! Handing jobs (tiles, photon batches) from one queue to whichever worker
//! is free. A worker whose call fails gives its job back and is retired;
//! the others finish the queue. Results come back in job order, so
//! whatever merges them never depends on who answered first.

use crate::pool::WorkerConn;
use sppm_proto::pb::worker_client::WorkerClient;
use std::collections::VecDeque;
use std::future::Future;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use tonic::transport::Channel;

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
    pub failures: u64,
}

impl WorkerStats {
    pub fn add(&mut self, other: &WorkerStats) {
        self.jobs += other.jobs;
        self.samples += other.samples;
        self.seconds += other.seconds;
        self.failures += other.failures;
    }
}

/// Runs every job on `workers`; `call` does one job on one worker.
/// Returns the outputs in job order, each worker's stats, and whether each
/// worker is still usable.
pub async fn run<J, O, F, Fut>(
    workers: &[WorkerConn],
    jobs: Vec<J>,
    call: F,
    progress: Arc<dyn Fn(u64) + Send + Sync>,
) -> Result<(Vec<O>, Vec<(WorkerStats, bool)>), ScheduleError>
where
    J: Clone + Send + 'static,
    O: Send + 'static,
    F: Fn(WorkerClient<Channel>, J) -> Fut + Send + Sync + 'static,
    Fut: Future<Output = Result<Done<O>, Fault>> + Send,
{
    let total = jobs.len();
    let queue: Arc<Mutex<VecDeque<(usize, J)>>> =
        Arc::new(Mutex::new(jobs.into_iter().enumerate().collect()));
    // Jobs not yet done: a worker with nothing to take waits while this is
    // positive, in case a failing worker gives its job back.
    let remaining = Arc::new(AtomicUsize::new(total));
    let call = Arc::new(call);
    let (tx, mut rx) = tokio::sync::mpsc::unbounded_channel::<(usize, O)>();
    let mut tasks = Vec::new();
    for conn in workers {
        let (queue, remaining, call, tx, progress) = (
            queue.clone(),
            remaining.clone(),
            call.clone(),
            tx.clone(),
            progress.clone(),
        );
        let (client, addr) = (conn.client.clone(), conn.addr.clone());
        tasks.push(tokio::spawn(async move {
            let mut stats = WorkerStats {
                addr: addr.clone(),
                ..Default::default()
            };
            loop {
                let next = queue.lock().unwrap().pop_front();
                let Some((index, job)) = next else {
                    if remaining.load(Ordering::SeqCst) == 0 {
                        return (stats, None);
                    }
                    tokio::time::sleep(std::time::Duration::from_millis(2)).await;
                    continue;
                };
                match call(client.clone(), job.clone()).await {
                    Ok((out, samples, seconds)) => {
                        stats.jobs += 1;
                        stats.samples += samples;
                        stats.seconds += seconds;
                        progress(samples);
                        remaining.fetch_sub(1, Ordering::SeqCst);
                        let _ = tx.send((index, out));
                    }
                    Err(fault) => {
                        queue.lock().unwrap().push_front((index, job));
                        stats.failures += 1;
                        tracing::warn!(worker = %addr, message = %fault.message, "worker failed; its job goes to another");
                        let fault = Fault {
                            message: format!("worker {addr}: {}", fault.message),
                            ..fault
                        };
                        return (stats, Some(fault));
                    }
                }
            }
        }));
    }
    drop(tx);
    let mut outputs: Vec<Option<O>> = (0..total).map(|_| None).collect();
    let mut done = 0;
    while done < total {
        let Some((i, o)) = rx.recv().await else { break };
        if outputs[i].is_none() {
            done += 1;
        }
        outputs[i] = Some(o);
    }
    let mut stats = Vec::new();
    let mut last = None;
    for t in tasks {
        match t.await {
            Ok((s, fault)) => {
                stats.push((s, fault.is_none()));
                if fault.is_some() {
                    last = fault;
                }
            }
            Err(e) => {
                last = Some(Fault {
                    code: tonic::Code::Internal,
                    message: e.to_string(),
                })
            }
        }
    }
    if done < total {
        return Err(match last {
            Some(f) if f.code == tonic::Code::InvalidArgument => ScheduleError::Refused(f.message),
            Some(f) => ScheduleError::NoWorkers(f.message),
            None => ScheduleError::NoWorkers("no worker was available".into()),
        });
    }
    Ok((
        outputs
            .into_iter()
            .map(|o| o.expect("every job done"))
            .collect(),
        stats,
    ))
}
