//! [`Cluster::broadcast`]: one call to every live worker at once.

use super::{Client, Cluster, ClusterError, Done, Fault, Late, Share};

/// How a broadcast's requests go on the wire.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Requests {
    /// Compressed by gRPC, once per worker: large and the same for all
    /// (photon maps, irradiance records).
    Compressed,
    /// As they are: small, or compressed already, once for all (the
    /// radii). zstd sets up a context for every message it compresses.
    AsTheyAre,
}
use std::future::Future;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

impl Cluster {
    /// One call to every live worker at once, `request(share)` each, under
    /// the deadline of `kind`. A worker that fails is retired, one that is
    /// late goes on probation; `wire` says whether gRPC compresses the
    /// requests; when `divided` (the requests depend on how
    /// many workers there are), the call is then repeated with the others,
    /// so every share is answered exactly once. Returns the outputs in
    /// worker order and the workers' own seconds.
    pub async fn broadcast<R, O, F, Fut>(
        &mut self,
        kind: &'static str,
        request: impl Fn(Share) -> R,
        divided: bool,
        wire: Requests,
        call: F,
    ) -> Result<(Vec<O>, f64), ClusterError>
    where
        R: Send + 'static,
        O: Send + 'static,
        F: Fn(Client, R) -> Fut,
        Fut: Future<Output = Result<Done<O>, Fault>> + Send + 'static,
    {
        self.broadcast_to(kind, |s| Some(request(s)), divided, wire, call)
            .await
    }

    /// [`Cluster::broadcast`] to the live workers whose `request` is
    /// `Some` (the relays of an aggregation tree); the others are not
    /// called and stay live.
    pub async fn broadcast_to<R, O, F, Fut>(
        &mut self,
        kind: &'static str,
        request: impl Fn(Share) -> Option<R>,
        divided: bool,
        wire: Requests,
        call: F,
    ) -> Result<(Vec<O>, f64), ClusterError>
    where
        R: Send + 'static,
        O: Send + 'static,
        F: Fn(Client, R) -> Fut,
        Fut: Future<Output = Result<Done<O>, Fault>> + Send + 'static,
    {
        let mut last = String::from("no worker was available");
        loop {
            if self.live.is_empty() {
                return Err(ClusterError::NoWorkers(format!("{kind}: {last}")));
            }
            let limit = self.deadline.limit(self.slowest.get(kind).copied());
            let count = self.live.len() as u32;
            let started = Instant::now();
            let (flags, calls): (Vec<_>, Vec<_>) = self
                .live
                .iter()
                .enumerate()
                .map(|(index, conn)| {
                    let share = Share {
                        index: index as u32,
                        count,
                    };
                    match request(share) {
                        // Not called: a flag all the same, to keep the
                        // lists in worker order.
                        None => (
                            Arc::new(AtomicBool::new(true)),
                            futures::future::Either::Left(async { Ok(None) }),
                        ),
                        Some(req) => {
                            let client = match wire {
                                Requests::Compressed => conn.client.clone(),
                                Requests::AsTheyAre => conn.plain.clone(),
                            };
                            let (flag, answer) = timed_call(call(client, req), limit);
                            (flag, futures::future::Either::Right(answer))
                        }
                    }
                })
                .unzip();
            let results = futures::future::join_all(calls).await;
            let (outputs, busy, failed) = self.sort_answers(kind, flags, results, &mut last)?;
            if failed && divided {
                continue;
            }
            if self.live.is_empty() {
                return Err(ClusterError::NoWorkers(format!("{kind}: {last}")));
            }
            let took = started.elapsed();
            let slowest = self.slowest.entry(kind).or_insert(took);
            *slowest = (*slowest).max(took);
            return Ok((outputs, busy));
        }
    }

    /// Takes the answers of one round (in the order of `self.live`): the
    /// workers that answered stay live, one that failed is retired, one
    /// that was late goes on probation. Returns the outputs, the workers'
    /// own seconds, and whether any worker fell out; `last` is the last
    /// fault's message.
    fn sort_answers<O>(
        &mut self,
        kind: &'static str,
        flags: Vec<Arc<AtomicBool>>,
        results: Vec<Result<Option<Done<O>>, Fault>>,
        last: &mut String,
    ) -> Result<(Vec<O>, f64, bool), ClusterError> {
        let mut outputs = Vec::new();
        let mut busy = 0.0;
        let mut kept = Vec::new();
        let mut failed = false;
        let mut refused = Vec::new();
        for ((conn, flag), r) in std::mem::take(&mut self.live)
            .into_iter()
            .zip(flags)
            .zip(results)
        {
            match r {
                Ok(None) => kept.push(conn),
                Ok(Some((out, _, seconds))) => {
                    outputs.push(out);
                    busy += seconds;
                    kept.push(conn);
                }
                Err(f) if f.refuses_the_request() => refused.push((conn, f)),
                Err(f) => {
                    failed = true;
                    *last = format!("worker {}: {}", conn.addr, f.message);
                    tracing::warn!(worker = %conn.addr, message = %f.message, "{kind} failed; the worker sits out");
                    if f.code == tonic::Code::DeadlineExceeded {
                        self.stats_of(&conn.addr).late += 1;
                        self.probation.push(Late { conn, ended: flag });
                    } else {
                        self.stats_of(&conn.addr).failures += 1;
                        self.fail(conn, &f);
                    }
                }
            }
        }
        // A request refused (as invalid, or its photons overflowing) by
        // every worker that answered is wrong: no worker would take it.
        // Refused by some while others took theirs, the refusers are the
        // faulty ones, and are retired.
        if outputs.is_empty() && !refused.is_empty() {
            self.live = kept;
            self.live.extend(refused.iter().map(|(c, _)| c.clone()));
            return Err(ClusterError::Refused(refused.swap_remove(0).1.message));
        }
        for (conn, f) in refused {
            failed = true;
            *last = format!("worker {}: {}", conn.addr, f.message);
            tracing::warn!(worker = %conn.addr, message = %f.message, "{kind} refused by this worker alone; retired");
            self.stats_of(&conn.addr).failures += 1;
            self.fail(conn, &f);
        }
        self.live = kept;
        Ok((outputs, busy, failed))
    }
}

/// One worker's call under `limit`, on a task of its own, so a stalled
/// worker's call runs on (and raises the flag returned when it ends) after
/// we stop waiting for it.
fn timed_call<O: Send + 'static>(
    call: impl Future<Output = Result<Done<O>, Fault>> + Send + 'static,
    limit: Duration,
) -> (
    Arc<AtomicBool>,
    impl Future<Output = Result<Option<Done<O>>, Fault>>,
) {
    let flag = Arc::new(AtomicBool::new(false));
    let raised = flag.clone();
    let task = tokio::spawn(async move {
        let r = call.await;
        raised.store(true, Ordering::SeqCst);
        r
    });
    let answer = async move {
        match tokio::time::timeout(limit, task).await {
            Err(_) => Err(Fault {
                code: tonic::Code::DeadlineExceeded,
                message: format!("missed its {:.1} s deadline", limit.as_secs_f64()),
            }),
            Ok(Err(e)) => Err(Fault {
                code: tonic::Code::Internal,
                message: e.to_string(),
            }),
            Ok(Ok(r)) => r.map(Some),
        }
    };
    (flag, answer)
}
