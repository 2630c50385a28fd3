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
        deadline_ms: wait.map_or(0, |w| w.as_millis().min(u32::MAX as u128) as u32),
        ..base.clone()
    }
}

impl Children {
    /// Every child's answer to `base` with its share, all begun at once;
    /// `token` is presented to each.
    pub async fn begin(
        &self,
        base: &pb::IterationRequest,
        children: &[pb::BeginChild],
        token: Option<&str>,
    ) -> Vec<Result<pb::IterationReply, Status>> {
        // Our caller's deadline, of which each child gets 3/4.
        let wait = child_wait(base.deadline_ms);
        let mut calls = tokio::task::JoinSet::new();
        for (k, child) in children.iter().enumerate() {
            let r = with_token(child_request(base, child, wait), token);
            let client = self.client(&child.address);
            calls.spawn(async move {
                let call = async {
                    let (mut c, r) = (client?, r?);
                    c.begin_iteration(r).await.map(|r| r.into_inner())
                };
                (k, within(wait, "answer", call).await)
            });
        }
        let mut out = calls.join_all().await;
        out.sort_by_key(|o| o.0);
        out.into_iter().map(|(_, r)| r).collect()
    }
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
        let r = r.and_then(|r| {
            if r.iteration == own.iteration {
                Ok(r)
            } else {
                Err(Status::data_loss(format!(
                    "answered iteration {}",
                    r.iteration
                )))
            }
        });
        match r {
            Ok(r) => {
                own.below.push(pb::Began {
                    address: child.address.clone(),
                    ld_first_row: child.ld_first_row,
                    ld_rows: child.ld_rows,
                    ld: r.ld,
                    radii: r.radii,
                    visible_points: r.visible_points,
                    seconds: r.seconds,
                    ahead: r.ahead,
                });
                own.below.extend(r.below);
                own.left_out.extend(r.left_out);
            }
            Err(e) => {
                tracing::warn!(
                    child = %child.address,
                    error = %e.message(),
                    "a child did not begin the iteration; it is left out"
                );
                own.left_out.push(child.address.clone());
            }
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
