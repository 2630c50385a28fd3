//! A worker as a relay of the aggregation tree's `BeginIteration`
//! (`IterationRequest.children`): it begins the iteration on its children
//! at once, while it traces its own camera pass, each with the same
//! request (radii and all) but for the child's rows, first batch and
//! subtree, and answers for its whole subtree: its own direct light, and
//! each worker's below it in `below`. A child that fails, or is not back
//! within 3/4 of the caller's deadline, is named in `left_out`; the
//! coordinator then begins the iteration again without it, so every row's
//! direct light is counted exactly once. The coordinator makes C calls an
//! iteration for the camera pass, whatever the number of workers.
//!
//! Step 2 of an SPPM/PPM iteration, down the tree (docs/design.md, "The iteration, step by step").

use super::relay::{Children, child_wait, with_token, within};
use sppm_proto::pb;
use std::time::Duration;
use tonic::Status;

/// `base` (a relay's own request, without its children) for `child`.
fn child_request(
    base: &pb::IterationRequest,
    child: &pb::BeginChild,
    wait: Option<Duration>,
) -> pb::IterationRequest {
    pb::IterationRequest {
        ld_first_row: child.ld_first_row,
        ld_rows: child.ld_rows,
        first_batch: child.first_batch,
        children: child.children.clone(),
        deadline_ms: deadline_ms(wait),
        ..base.clone()
    }
}

/// A child's client, as the relay reaches it.
type Client = sppm_proto::pb::worker_client::WorkerClient<tonic::transport::Channel>;

/// The deadline a relay gives a child: 3/4 of its own (0: none).
fn deadline_ms(wait: Option<Duration>) -> u32 {
    wait.map_or(0, |w| w.as_millis().min(u32::MAX as u128) as u32)
}

impl Children {
    /// `call` on every child at once with `request(child)`, each under 3/4
    /// of the caller's `deadline_ms`, `token` presented to each; the
    /// answers in the children's order.
    async fn each<Q, A, Fut>(
        &self,
        children: &[pb::BeginChild],
        deadline_ms: u32,
        token: Option<&str>,
        request: impl Fn(&pb::BeginChild, Option<Duration>) -> Q,
        call: impl Fn(Client, tonic::Request<Q>) -> Fut,
    ) -> Vec<Result<A, Status>>
    where
        Q: Send + 'static,
        A: Send + 'static,
        Fut: std::future::Future<Output = Result<A, Status>> + Send + 'static,
    {
        let wait = child_wait(deadline_ms);
        let mut calls = tokio::task::JoinSet::new();
        for (k, child) in children.iter().enumerate() {
            let started = self
                .client(&child.address)
                .and_then(|c| Ok(call(c, with_token(request(child, wait), token)?)));
            calls.spawn(async move {
                let answer = async { started?.await };
                (k, within(wait, "answer", answer).await)
            });
        }
        let mut out = calls.join_all().await;
        out.sort_by_key(|o| o.0);
        out.into_iter().map(|(_, r)| r).collect()
    }

    /// Every child's answer to `base` with its share, all begun at once;
    /// `token` is presented to each.
    pub async fn begin(
        &self,
        base: &pb::IterationRequest,
        children: &[pb::BeginChild],
        token: Option<&str>,
    ) -> Vec<Result<pb::IterationReply, Status>> {
        let request = |child: &pb::BeginChild, wait| child_request(base, child, wait);
        let call =
            |mut c: Client, r| async move { c.begin_iteration(r).await.map(|r| r.into_inner()) };
        self.each(children, base.deadline_ms, token, request, call)
            .await
    }

    /// Every child's answer to the divided pass's shared points `base`,
    /// each with its own first batch and subtree, all at once.
    pub async fn share(
        &self,
        base: &pb::SharedPoints,
        children: &[pb::BeginChild],
        token: Option<&str>,
    ) -> Vec<Result<pb::PointsShared, Status>> {
        let request = |child: &pb::BeginChild, wait| pb::SharedPoints {
            first_batch: child.first_batch,
            children: child.children.clone(),
            deadline_ms: deadline_ms(wait),
            ..base.clone()
        };
        let call = |mut c: Client, r| async move {
            c.share_visible_points(r).await.map(|r| r.into_inner())
        };
        self.each(children, base.deadline_ms, token, request, call)
            .await
    }
}

/// `got`, a child's answer, if it answered and for `iteration`; else
/// why it is left out (said in the log, with `what` it did not do).
fn good<T>(
    got: Result<T, Status>,
    iteration_of: impl Fn(&T) -> u64,
    (iteration, child, what): (u64, &str, &str),
) -> Option<T> {
    let r = got.and_then(|r| match iteration_of(&r) {
        i if i == iteration => Ok(r),
        i => Err(Status::data_loss(format!("answered iteration {i}"))),
    });
    r.map_err(|e| {
        tracing::warn!(child = %child, error = %e.message(), "a child did not {what}; it is left out")
    })
    .ok()
}

/// `own` answer to the shared points with `children`'s (`got`, in the
/// same order): each good child in `below`, and its own `below` after
/// it; each bad one in `left_out`, with every child's own.
pub fn gather_shared(
    mut own: pb::PointsShared,
    children: &[pb::BeginChild],
    got: Vec<Result<pb::PointsShared, Status>>,
) -> pb::PointsShared {
    for (child, r) in children.iter().zip(got) {
        let on = (
            own.iteration,
            child.address.as_str(),
            "take the shared visible points",
        );
        match good(r, |r| r.iteration, on) {
            Some(r) => {
                own.below.push(child.address.clone());
                own.below.extend(r.below);
                own.left_out.extend(r.left_out);
            }
            None => own.left_out.push(child.address.clone()),
        }
    }
    own
}

/// `own` answer with `children`'s answers (`got`, in the same order)
/// gathered under it: each good child in `below` with the rows it was
/// given, and its own `below` after it; each bad one (failed, late, or of
/// another iteration) in `left_out`, with every child's own.
pub fn gather(
    mut own: pb::IterationReply,
    children: &[pb::BeginChild],
    got: Vec<Result<pb::IterationReply, Status>>,
) -> pb::IterationReply {
    for (child, r) in children.iter().zip(got) {
        let on = (own.iteration, child.address.as_str(), "begin the iteration");
        match good(r, |r| r.iteration, on) {
            Some(r) => {
                own.below.push(pb::Began {
                    address: child.address.clone(),
                    ld_first_row: child.ld_first_row,
                    ld_rows: child.ld_rows,
                    ld: r.ld,
                    radii: r.radii,
                    points: r.points,
                    visible_points: r.visible_points,
                    seconds: r.seconds,
                    ahead: r.ahead,
                });
                own.below.extend(r.below);
                own.left_out.extend(r.left_out);
            }
            None => own.left_out.push(child.address.clone()),
        }
    }
    own
}

#[cfg(test)]
mod tests {
    use super::*;

    fn child(
        address: &str,
        first: u32,
        rows: u32,
        children: Vec<pb::BeginChild>,
    ) -> pb::BeginChild {
        pb::BeginChild {
            address: address.into(),
            ld_first_row: first,
            ld_rows: rows,
            first_batch: Some(pb::PhotonRange { first: 7, count: 3 }),
            children,
        }
    }

    fn reply(iteration: u64, ld: &[u8]) -> pb::IterationReply {
        pb::IterationReply {
            iteration,
            ld: ld.to_vec().into(),
            ..Default::default()
        }
    }

    /// A child's request is the relay's but for its share, its subtree and
    /// 3/4 of the deadline.
    #[test]
    fn a_child_begins_with_its_own_share() {
        let base = pb::IterationRequest {
            iteration: 4,
            radii: vec![1, 2, 3].into(),
            ld_first_row: 0,
            ld_rows: 2,
            deadline_ms: 1000,
            ..Default::default()
        };
        let grand = child("g", 6, 2, Vec::new());
        let c = child("c", 2, 2, vec![grand.clone()]);
        let r = child_request(&base, &c, child_wait(base.deadline_ms));
        assert_eq!((r.ld_first_row, r.ld_rows, r.deadline_ms), (2, 2, 750));
        assert_eq!(r.first_batch, c.first_batch);
        assert_eq!(r.children, [grand]);
        assert_eq!((r.iteration, &r.radii), (4, &base.radii));
    }

    /// Good children come up with their rows, those below them after them;
    /// a failed child and one of another iteration are left out, and so is
    /// every worker a child left out itself.
    #[test]
    fn good_children_come_up_and_bad_ones_are_left_out() {
        let kids = [
            child("a", 2, 2, Vec::new()),
            child("b", 4, 2, Vec::new()),
            child("c", 6, 2, Vec::new()),
        ];
        let mut a = reply(3, &[1]);
        a.below.push(pb::Began {
            address: "deep".into(),
            ld_first_row: 8,
            ld_rows: 1,
            ..Default::default()
        });
        a.left_out.push("deeper".into());
        let got = vec![Ok(a), Err(Status::unavailable("gone")), Ok(reply(2, &[3]))];
        let all = gather(reply(3, &[0]), &kids, got);
        let below: Vec<_> = all
            .below
            .iter()
            .map(|b| (b.address.as_str(), b.ld_first_row, b.ld_rows))
            .collect();
        assert_eq!(below, [("a", 2, 2), ("deep", 8, 1)]);
        assert_eq!(all.below[0].ld, vec![1u8]);
        assert_eq!(all.left_out, ["deeper", "b", "c"]);
        assert_eq!(all.ld, vec![0u8]);
    }
}
