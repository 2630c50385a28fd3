//! The divided camera pass (docs/design.md, "The divided camera pass"):
//! each worker traces the visible points of its own direct-light rows
//! (`IterationRequest.divided`), answers them with its direct light, and
//! the coordinator passes every share's points, unread, to every worker
//! (`ShareVisiblePoints`: flat, or down the aggregation tree), which lays
//! them beside its own in pixel order and builds the whole grid. A pixel's
//! visible point comes from `(seed, iteration, pixel)` whoever traces it,
//! so the grid, and the image, are the same bytes as with the whole pass
//! traced by every worker. Moving the points costs bytes where tracing
//! them costs time; [`Rule`] picks per render by measuring both.

use super::camera::LdRows;
use crate::cli::CameraPass;
use crate::cluster::{Client, Cluster, ClusterError, Fault, Requests, Share, tree};
use crate::settings::ProgressiveSettings;
use sppm_proto::pb;
use std::collections::HashSet;
use std::sync::Arc;

/// Which camera pass an iteration traces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Pass {
    /// Every worker traces every pixel's visible point.
    Whole,
    /// Each worker its own rows', then the points are shared.
    Divided,
}

/// Iterations of the trial under `--camera-pass auto`, after the first
/// (a warm-up, whole): whole and divided in turn, two each.
pub const TRIAL: u64 = 4;

/// The largest bytes a visible point takes on the wire before zstd
/// (`sppm_worker::service::points`): past `MAX_MESSAGE_BYTES / 2` of them
/// the points of one message could not be sent, and the pass stays whole.
pub const POINT_BYTES: u64 = 106;

/// How a render picks its camera pass: as `--camera-pass` says; for
/// `auto`, whole with one worker, else by a trial that measures both on
/// the render itself (the iteration's camera, photon and take wall time,
/// which holds all they change), and keeps the faster for the rest.
#[derive(Clone, Debug)]
pub struct Rule {
    setting: CameraPass,
    /// Seconds of the trial's whole and divided iterations, and how many.
    seconds: [f64; 2],
    counts: [u32; 2],
    chosen: Option<Pass>,
}

impl Rule {
    pub fn new(setting: CameraPass) -> Rule {
        Rule {
            setting,
            seconds: [0.0; 2],
            counts: [0; 2],
            chosen: None,
        }
    }

    /// The pass of this run's iteration `k` (0 the first) with `workers`
    /// live and at most `regions` visible points (regions times eye rays).
    pub fn pass(&self, k: u64, workers: usize, regions: usize) -> Pass {
        let fits = regions as u64 * POINT_BYTES <= sppm_proto::MAX_MESSAGE_BYTES as u64 / 2;
        match self.setting {
            _ if !fits => Pass::Whole,
            CameraPass::Whole => Pass::Whole,
            CameraPass::Divided => Pass::Divided,
            CameraPass::Auto if workers < 2 || k == 0 => Pass::Whole,
            CameraPass::Auto if k <= TRIAL => {
                if k % 2 == 1 {
                    Pass::Whole
                } else {
                    Pass::Divided
                }
            }
            CameraPass::Auto => self.chosen.unwrap_or(Pass::Whole),
        }
    }

    /// Iteration `k` took `seconds` with `pass`; at the trial's end, the
    /// choice and the line that says it. Only iterations that ran the
    /// trial's pass count (with one worker the pass stays whole and
    /// nothing is chosen or said; whole is kept).
    pub fn record(&mut self, k: u64, pass: Pass, seconds: f64) -> Option<String> {
        if self.setting != CameraPass::Auto || k == 0 || k > TRIAL || self.chosen.is_some() {
            return None;
        }
        let trial = if k % 2 == 1 {
            Pass::Whole
        } else {
            Pass::Divided
        };
        if pass == trial {
            let i = (pass == Pass::Divided) as usize;
            self.seconds[i] += seconds;
            self.counts[i] += 1;
        }
        if k < TRIAL {
            return None;
        }
        if self.counts.contains(&0) {
            self.chosen = Some(Pass::Whole);
            return None;
        }
        let [whole, divided] = [0, 1].map(|i| self.seconds[i] / self.counts[i] as f64);
        let pick = if divided < whole {
            Pass::Divided
        } else {
            Pass::Whole
        };
        self.chosen = Some(pick);
        Some(format!(
            "camera pass {}: {divided:.3} s an iteration divided among the workers, {whole:.3} s traced whole by each (iterations 1-{TRIAL})",
            if pick == Pass::Divided {
                "divided"
            } else {
                "whole"
            },
        ))
    }
}

/// Every share's points, in row order.
fn point_rows(rows: &[LdRows]) -> Vec<pb::PointRows> {
    let mut all: Vec<pb::PointRows> = rows
        .iter()
        .map(|r| pb::PointRows {
            first_row: r.first,
            rows: r.rows,
            points: r.points.clone(),
        })
        .collect();
    all.sort_by_key(|r| r.first_row);
    all
}

fn first_batch(jobs: &[(u64, u32)], index: usize) -> Option<pb::PhotonRange> {
    jobs.get(index)
        .map(|&(first, count)| pb::PhotonRange { first, count })
}

/// The divided pass's second step: every worker that answered the camera
/// pass (`rows`) is sent the others' points and its first batch; with a
/// tree (`tree`: the live addresses), the roots are, and relay them down.
/// How many first batches went out (one a worker, `jobs[..n]`), or `None`
/// if a worker was lost on the way (the pass is then begun again without
/// it: the workers that took the points have them in an iteration that
/// the next `BeginIteration` replaces).
pub async fn share_points(
    cluster: &mut Cluster,
    s: &ProgressiveSettings,
    (iteration, render): (u64, u64),
    jobs: &[(u64, u32)],
    rows: &[LdRows],
    tree: Option<Vec<String>>,
) -> Result<Option<usize>, ClusterError> {
    let n = cluster.live();
    if n != rows.len() {
        return Ok(None);
    }
    let base = pb::SharedPoints {
        scene_hash: cluster.scene_hash().to_vec().into(),
        iteration,
        render,
        rows: point_rows(rows),
        ..Default::default()
    };
    let got = match tree {
        Some(addrs) => down_the_tree(cluster, s, &base, jobs, addrs).await?,
        None => flat(cluster, s, &base, jobs).await?,
    };
    Ok((got == n).then_some(n.min(jobs.len())))
}

/// Checks an answer's iteration.
fn answered(r: &pb::PointsShared, iteration: u64) -> Result<(), Fault> {
    if r.iteration != iteration {
        return Err(Fault::data_loss(format!(
            "took the points of iteration {} for {iteration}",
            r.iteration
        )));
    }
    Ok(())
}

/// Every worker called itself, each sent the points of the rows but its
/// own. How many answered.
async fn flat(
    cluster: &mut Cluster,
    s: &ProgressiveSettings,
    base: &pb::SharedPoints,
    jobs: &[(u64, u32)],
) -> Result<usize, ClusterError> {
    let height = s.iteration.height;
    let request = |share: Share| {
        let (first, end) = share.rows(height);
        pb::SharedPoints {
            rows: base
                .rows
                .iter()
                .filter(|r| (r.first_row, r.rows) != (first, end - first))
                .cloned()
                .collect(),
            first_batch: first_batch(jobs, share.index as usize),
            ..base.clone()
        }
    };
    let iteration = base.iteration;
    let call = move |mut client: Client, req: pb::SharedPoints| async move {
        let r = client.share_visible_points(req).await?.into_inner();
        answered(&r, iteration)?;
        Ok(((), 0, r.seconds))
    };
    // Not repeated on a failure: the pass is begun again instead.
    let (got, _) = cluster
        .broadcast("visible points", request, false, Requests::AsTheyAre, call)
        .await?;
    Ok(got.len())
}

/// `node`'s children as a `SharedPoints` names them (their rows unread).
fn children(node: &tree::Node, addrs: &[String], jobs: &[(u64, u32)]) -> Vec<pb::BeginChild> {
    node.children
        .iter()
        .map(|c| pb::BeginChild {
            address: addrs[c.index].clone(),
            first_batch: first_batch(jobs, c.index),
            children: children(c, addrs, jobs),
            ..Default::default()
        })
        .collect()
}

/// Every address in `node`'s subtree but its own.
fn below(node: &tree::Node, addrs: &[String], out: &mut HashSet<String>) {
    for c in &node.children {
        out.insert(addrs[c.index].clone());
        below(c, addrs, out);
    }
}

/// The points to the tree's roots, each relaying them to its subtree.
/// How many workers took them; those a relay left out go on probation.
async fn down_the_tree(
    cluster: &mut Cluster,
    s: &ProgressiveSettings,
    base: &pb::SharedPoints,
    jobs: &[(u64, u32)],
    addrs: Vec<String>,
) -> Result<usize, ClusterError> {
    let top = tree::tree(
        addrs.len(),
        s.coordinator_fan_in as usize,
        s.fan_in as usize,
    );
    let addrs = Arc::new(addrs);
    let deadline_ms = cluster.limit_ms("visible points");
    let request = |share: Share| {
        let root = top.iter().find(|t| t.index == share.index as usize)?;
        let mut expect = HashSet::new();
        below(root, &addrs, &mut expect);
        let req = pb::SharedPoints {
            first_batch: first_batch(jobs, root.index),
            children: children(root, &addrs, jobs),
            deadline_ms,
            ..base.clone()
        };
        Some((req, expect))
    };
    let iteration = base.iteration;
    let call = move |mut client: Client, (req, expect): (pb::SharedPoints, HashSet<String>)| async move {
        let r = client.share_visible_points(req).await?.into_inner();
        answered(&r, iteration)?;
        let took: HashSet<String> = r.below.iter().cloned().collect();
        let left: HashSet<String> = r.left_out.iter().cloned().collect();
        if took.len() != r.below.len() || !took.is_disjoint(&left) || !(&took | &left).eq(&expect) {
            return Err(Fault::data_loss(
                "answered the shared points for workers other than its subtree's",
            ));
        }
        Ok(((took.len() + 1, r.left_out), 0, r.seconds))
    };
    let (got, _) = cluster
        .broadcast_to("visible points", request, false, Requests::AsTheyAre, call)
        .await?;
    let left_out: Vec<String> = got.iter().flat_map(|g| g.1.iter().cloned()).collect();
    cluster.put_on_probation(&left_out);
    let took: usize = got.iter().map(|g| g.0).sum();
    Ok(if left_out.is_empty() { took } else { 0 })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Auto: whole with one worker and at the warm-up, then whole and
    /// divided in turn, then the faster of the two for good.
    #[test]
    fn auto_tries_both_and_keeps_the_faster() {
        let mut r = Rule::new(CameraPass::Auto);
        assert_eq!(r.pass(3, 1, 100), Pass::Whole);
        let trial: Vec<Pass> = (0..=TRIAL).map(|k| r.pass(k, 2, 100)).collect();
        use Pass::*;
        assert_eq!(trial, [Whole, Whole, Divided, Whole, Divided]);
        let times = [9.0, 1.0, 0.8, 1.1, 0.7];
        let said: Vec<Option<String>> = (0..=TRIAL)
            .map(|k| r.record(k, trial[k as usize], times[k as usize]))
            .collect();
        assert!(said[..TRIAL as usize].iter().all(Option::is_none));
        let line = said[TRIAL as usize].clone().expect("the choice is said");
        assert!(line.starts_with("camera pass divided: 0.750 s"), "{line}");
        assert!(line.contains("1.050 s traced whole"), "{line}");
        assert_eq!(r.pass(TRIAL + 1, 2, 100), Divided);
        assert_eq!(r.record(TRIAL + 1, Divided, 5.0), None);
        // One worker: all whole, nothing said, whole kept.
        let mut r = Rule::new(CameraPass::Auto);
        let said: Vec<_> = (0..=TRIAL)
            .map(|k| r.record(k, r.pass(k, 1, 100), 1.0))
            .collect();
        assert!(said.iter().all(Option::is_none), "{said:?}");
        assert_eq!(r.pass(TRIAL + 1, 2, 100), Whole);
        // Slower divided: whole is kept.
        let mut r = Rule::new(CameraPass::Auto);
        for (k, t) in [(1, 1.0), (2, 1.2), (3, 1.0), (4, 1.3)] {
            r.record(k, r.pass(k, 2, 100), t);
        }
        assert_eq!(r.pass(9, 2, 100), Whole);
    }

    /// As told, but never past what one message can carry.
    #[test]
    fn a_setting_is_kept_unless_the_points_cannot_be_sent() {
        let r = Rule::new(CameraPass::Divided);
        assert_eq!(r.pass(0, 1, 100), Pass::Divided);
        assert_eq!(r.pass(0, 2, 1 << 25), Pass::Whole);
        assert_eq!(Rule::new(CameraPass::Whole).pass(7, 4, 100), Pass::Whole);
        let mut r = Rule::new(CameraPass::Divided);
        assert_eq!(r.record(2, Pass::Divided, 1.0), None);
    }
}
