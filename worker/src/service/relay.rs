//! A worker as a relay of the aggregation tree (`PartialRequest.children`):
//! it takes its children's partials while its own is taken, adds them up
//! (exact integers, `RegionSums::add`) and answers with one
//! partial for the whole subtree. Ranges that overlap (both copies of a
//! backed-up batch finished in the subtree) are kept with their sums: the
//! coordinator takes the extra copy out. A child that fails, or whose
//! partial is bad, is left out and named in the log: its photons are then
//! missing from the answer, and the coordinator, which checks that every
//! photon is covered exactly once, has them traced again.
//!
//! Step 3 of an SPPM/PPM iteration: the take, up the tree (docs/design.md, "The iteration, step by step").

use sppm_proto::iteration::RegionSums;
use sppm_proto::pb::worker_client::WorkerClient;
use sppm_proto::{MAX_MESSAGE_BYTES, codec, pb};
use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use tonic::Status;
use tonic::transport::Channel;

/// Connections to children, kept from one take to the next.
#[derive(Clone, Default)]
pub struct Children {
    channels: Arc<Mutex<HashMap<String, Channel>>>,
}

impl Children {
    pub(super) fn client(&self, addr: &str) -> Result<WorkerClient<Channel>, Status> {
        let mut c = self.channels.lock().unwrap();
        let channel = match c.get(addr) {
            Some(ch) => ch.clone(),
            None => {
                let ch = Channel::from_shared(format!("http://{addr}"))
                    .map_err(|e| Status::invalid_argument(format!("child {addr}: {e}")))?
                    .tcp_nodelay(true)
                    .connect_lazy();
                c.insert(addr.to_string(), ch.clone());
                ch
            }
        };
        Ok(WorkerClient::new(channel)
            .max_decoding_message_size(MAX_MESSAGE_BYTES)
            .max_encoding_message_size(MAX_MESSAGE_BYTES))
    }

    /// Every child's partial of `req`'s iteration, taken at once, each
    /// with its own children; `token` is presented to each.
    pub async fn take(
        &self,
        req: &pb::PartialRequest,
        children: &[pb::Relay],
        token: Option<&str>,
    ) -> Vec<(String, Result<pb::PhotonPartial, Status>)> {
        let mut calls = tokio::task::JoinSet::new();
        // Our caller's deadline, of which each child gets 3/4.
        let wait = child_wait(req.deadline_ms);
        for (k, child) in children.iter().enumerate() {
            let addr = child.address.clone();
            let r = with_token(
                pb::PartialRequest {
                    scene_hash: req.scene_hash.clone(),
                    iteration: req.iteration,
                    children: child.children.clone(),
                    deadline_ms: wait.map_or(0, |w| w.as_millis() as u32),
                    round: req.round,
                    stripe: req.stripe,
                    stripes: req.stripes,
                },
                token,
            );
            let r = match r {
                Ok(r) => r,
                Err(e) => {
                    calls.spawn(async move { (k, addr, Err(e)) });
                    continue;
                }
            };
            let client = self.client(&addr);
            calls.spawn(async move {
                let call = async {
                    match client {
                        Ok(mut c) => c.take_partial(r).await.map(|p| p.into_inner()),
                        Err(e) => Err(e),
                    }
                };
                (k, addr, within(wait, "partial", call).await)
            });
        }
        let mut out: Vec<_> = calls.join_all().await.into_iter().collect::<Vec<(
            usize,
            String,
            Result<pb::PhotonPartial, Status>,
        )>>();
        out.sort_by_key(|o| o.0);
        out.into_iter().map(|(_, a, r)| (a, r)).collect()
    }
}

/// `msg` as a request presenting `token` (the render's), if any.
pub fn with_token<T>(msg: T, token: Option<&str>) -> Result<tonic::Request<T>, Status> {
    let mut r = tonic::Request::new(msg);
    if let Some(t) = token {
        let v = format!("Bearer {t}")
            .parse()
            .map_err(|_| Status::internal("the token is not ASCII"))?;
        r.metadata_mut().insert("authorization", v);
    }
    Ok(r)
}

/// `call`, given `wait` at most (none: as long as it takes); past it, a
/// `DEADLINE_EXCEEDED` that says no `what` came.
pub async fn within<T>(
    wait: Option<std::time::Duration>,
    what: &str,
    call: impl std::future::Future<Output = Result<T, Status>>,
) -> Result<T, Status> {
    match wait {
        None => call.await,
        Some(w) => tokio::time::timeout(w, call).await.unwrap_or_else(|_| {
            Err(Status::deadline_exceeded(format!(
                "no {what} within {} ms",
                w.as_millis()
            )))
        }),
    }
}

/// How long a relay waits for each child, given its caller's deadline:
/// 3/4 of it, so that the relay still answers in time without a stalled
/// child; no limit without a deadline.
pub fn child_wait(deadline_ms: u32) -> Option<std::time::Duration> {
    (deadline_ms > 0).then(|| std::time::Duration::from_millis(deadline_ms as u64 * 3 / 4))
}

/// `own` partial plus every good one of `children`, for an image of
/// `regions` regions, all in the stripe `bounds` (a child's regions outside
/// it leave the child out); `Err` only if the sums overflow. The partials are
/// decoded at once on the rayon pool and added pairwise (integers: the
/// same sums in any order), so a relay of F children costs about F
/// decodes over its cores, not one after another (16 x 24 ms on one core
/// at 512²).
pub fn add_up(
    own: pb::PhotonPartial,
    children: Vec<(String, Result<pb::PhotonPartial, Status>)>,
    regions: usize,
    bounds: (u32, u32),
) -> Result<pb::PhotonPartial, Status> {
    use rayon::prelude::*;
    let iteration = own.iteration;
    let ranges_of = |p: &pb::PhotonPartial| -> Vec<(u64, u32)> {
        p.ranges.iter().map(|r| (r.first, r.count)).collect()
    };
    let seconds = own.seconds;
    let (mine, theirs) = rayon::join(
        || {
            RegionSums::decode(&own, regions)
                .map_err(|e| Status::internal(format!("our own partial: {e}")))
        },
        || {
            children
                .into_par_iter()
                .map(|(addr, got)| {
                    let checked = got.map_err(|s| s.message().to_string()).and_then(|p| {
                        if p.iteration != iteration {
                            return Err(format!("a partial of iteration {}", p.iteration));
                        }
                        let arrays = RegionSums::decode_stripe(&p, regions, bounds)
                            .map_err(|e| e.to_string())?;
                        Ok((arrays, ranges_of(&p), p.left_out))
                    });
                    (addr, checked)
                })
                .collect::<Vec<_>>()
        },
    );
    let mut ranges = ranges_of(&own);
    let mut good = vec![mine?];
    let mut left_out = Vec::new();
    for (addr, checked) in theirs {
        match checked {
            Ok((arrays, r, below)) => {
                ranges = codec::merge_ranges(&ranges, &r);
                good.push(arrays);
                left_out.extend(below);
            }
            Err(message) => {
                tracing::warn!(
                    child = %addr,
                    %message,
                    "a child's partial is left out; its photons will be traced again"
                );
                left_out.push(addr);
            }
        }
    }
    let sums = good
        .into_par_iter()
        .map(Ok)
        .try_reduce_with(|a, b| a.add(&b))
        .expect("our own partial is there")
        .map_err(|e| Status::out_of_range(e.to_string()))?;
    let mut msg = sums.encode(iteration, &ranges);
    msg.seconds = seconds;
    msg.left_out = left_out;
    Ok(msg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_child_gets_three_quarters_of_its_relay_s_deadline() {
        assert_eq!(child_wait(0), None);
        assert_eq!(
            child_wait(1000),
            Some(std::time::Duration::from_millis(750))
        );
        // Two levels down: 3/4 of 3/4.
        assert_eq!(child_wait(750), Some(std::time::Duration::from_millis(562)));
    }

    fn partial(iteration: u64, ranges: &[(u64, u32)], entries: &[(u32, i64)]) -> pb::PhotonPartial {
        RegionSums {
            regions: entries.iter().map(|e| e.0).collect(),
            phi: entries.iter().map(|e| [e.1; 3]).collect(),
            m: entries.iter().map(|_| 1).collect(),
            bias: entries.iter().map(|e| [-e.1; 3]).collect(),
        }
        .encode(iteration, ranges)
    }

    /// Good children are added with their ranges, also one whose ranges
    /// overlap another's (both kept); a failed one, one of another
    /// iteration and one with regions outside the image are left out; an
    /// overflow is refused.
    #[test]
    fn good_children_are_added_and_bad_ones_left_out() {
        let own = partial(2, &[(0, 10)], &[(1, 5), (3, 1)]);
        let kids = vec![
            ("a".to_string(), {
                // A relay itself, which left out a child of its own.
                let mut p = partial(2, &[(20, 5)], &[(3, 2), (7, 4)]);
                p.left_out = vec!["deep".into()];
                Ok(p)
            }),
            ("b".to_string(), Err(Status::unavailable("gone"))),
            ("c".to_string(), Ok(partial(1, &[(40, 5)], &[(0, 1)]))),
            ("d".to_string(), Ok(partial(2, &[(50, 5)], &[(99, 1)]))),
            ("e".to_string(), Ok(partial(2, &[(8, 4)], &[(0, 1)]))),
            ("f".to_string(), Ok(partial(2, &[(10, 10)], &[(0, 9)]))),
        ];
        let sum = add_up(own, kids, 16, (0, 16)).unwrap();
        let ranges: Vec<_> = sum.ranges.iter().map(|r| (r.first, r.count)).collect();
        assert_eq!(ranges, vec![(0, 10), (8, 4), (10, 10), (20, 5)]);
        // Every child left out is named, also below a child that relays.
        assert_eq!(sum.left_out, ["deep", "b", "c", "d"]);
        let got = RegionSums::decode(&sum, 16).unwrap();
        assert_eq!(got.regions, vec![0, 1, 3, 7]);
        assert_eq!(got.phi, vec![[10; 3], [5; 3], [3; 3], [4; 3]]);
        assert_eq!(got.m, vec![2, 1, 2, 1]);
        let big = partial(2, &[(30, 1)], &[(1, i64::MAX)]);
        let own = partial(2, &[(0, 10)], &[(1, 5)]);
        let e = add_up(own, vec![("g".into(), Ok(big))], 16, (0, 16)).unwrap_err();
        assert_eq!(e.code(), tonic::Code::OutOfRange);
    }

    /// A relay of one stripe leaves out a child whose sums stray outside it.
    #[test]
    fn a_child_outside_the_stripe_is_left_out() {
        let own = partial(2, &[(0, 10)], &[(8, 5)]);
        let kids = vec![
            (
                "in".to_string(),
                Ok(partial(2, &[(10, 5)], &[(9, 1), (15, 2)])),
            ),
            ("out".to_string(), Ok(partial(2, &[(20, 5)], &[(7, 1)]))),
        ];
        let sum = add_up(own, kids, 16, (8, 16)).unwrap();
        assert_eq!(sum.left_out, ["out"]);
        let got = RegionSums::decode_stripe(&sum, 16, (8, 16)).unwrap();
        assert_eq!(got.regions, vec![8, 9, 15]);
    }
}
