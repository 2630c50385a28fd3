//! Steps 1-2 of an SPPM / PPM iteration on the coordinator: every live
//! worker makes the iteration's visible points with the current radii
//! and returns the direct light of its share of the rows. Each worker's
//! request carries its first photon job (`first_batch`), which it traces
//! once its own grid is ready. With a tree, `BeginIteration` goes to the
//! roots only, radii and all, and down it (each relay begins its
//! children); the answers come back up it: the coordinator makes C calls
//! an iteration for the camera pass, not one per worker, and its link
//! carries C copies of the radii.

use super::Regions;
use super::share::{Pass, share_points};
use crate::cluster::{Client, Cluster, ClusterError, Fault, Requests, Share, tree};
use crate::settings::ProgressiveSettings;
use sppm_proto::{codec, pb};
use std::collections::{HashMap, HashSet};
use std::sync::Arc;

/// What the camera pass gives the iteration: each worker's rows of direct
/// light, the workers' own seconds, and the photon jobs handed out with it.
pub struct CameraPass {
    pub rows: Vec<LdRows>,
    pub busy: f64,
    /// Jobs `jobs[..handed]` went out as first batches, one a worker.
    pub handed: usize,
}

/// The `BeginIteration` of `iteration` for the worker of `share`. Before
/// the last iteration it asks the worker to trace the next camera pass
/// ahead once the photons are traced (the pipelined iteration: the
/// visible points do not depend on the radii, and are traced while the
/// partials are taken and merged). A worker whose share changes by then
/// (the workers changed) traces its pass in `BeginIteration`, to the same
/// points.
fn iteration_request(
    s: &ProgressiveSettings,
    (scene_hash, iteration, render): ([u8; 32], u64, u64),
    share: Share,
    radii: bytes::Bytes,
    (pass, ahead): (Pass, Pass),
) -> pb::IterationRequest {
    let (first, end) = share.rows(s.iteration.height);
    let camera = |i: u64| if s.ppm { 0 } else { i };
    pb::IterationRequest {
        scene_hash: scene_hash.to_vec().into(),
        settings: Some((&s.iteration).into()),
        iteration,
        camera_iteration: camera(iteration),
        radii,
        ld_first_row: first,
        ld_rows: end - first,
        ahead_camera_iteration: (iteration + 1 < s.iterations).then(|| camera(iteration + 1)),
        first_batch: None,
        children: Vec::new(),
        deadline_ms: 0,
        render,
        divided: pass == Pass::Divided,
        ahead_divided: ahead == Pass::Divided,
    }
}

/// A number for this render on the wire (`IterationRequest.render`):
/// random, never 0, and no part of the image.
pub fn render_id() -> u64 {
    use std::hash::{BuildHasher, Hasher};
    let mut h = std::collections::hash_map::RandomState::new().build_hasher();
    h.write_u128(
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_nanos()),
    );
    h.write_u32(std::process::id());
    h.finish() | 1
}

/// Every live worker's camera pass; each returns the Ld of its share of
/// the rows, and every row's Ld is counted exactly once: a worker that
/// fails (or that a relay leaves out) is put aside and the pass begun
/// again on the others. The worker of share k is handed `jobs[k]` (if
/// there is one) to trace as its first batch: the jobs of the last
/// attempt's shares are the ones handed out (an attempt repeated begins
/// the iteration again on every worker, emptying its partial). `render`
/// names the render in every request (`super::run::render_id`). `passes`
/// says whether this iteration's pass, and the one traced ahead, are
/// divided (`super::share`): then each worker traces its own rows' visible
/// points, and the first batches go out with the points shared.
pub async fn camera_pass(
    cluster: &mut Cluster,
    s: &ProgressiveSettings,
    regions: &Regions,
    (iteration, render): (u64, u64),
    jobs: &[(u64, u32)],
    passes: (Pass, Pass),
) -> Result<CameraPass, ClusterError> {
    // Compressed once for every worker, and sent as it is.
    let radii = codec::pack_f32_zstd(&regions.radii_f32());
    let (c, f) = (s.coordinator_fan_in as usize, s.fan_in as usize);
    let divided = passes.0 == Pass::Divided;
    // Divided, the first batches wait for the points to be shared.
    let first_jobs = if divided { &[][..] } else { jobs };
    loop {
        let tree = cluster
            .relay_addrs()
            .filter(|addrs| tree::has_relays(addrs.len(), c, f));
        let on = (&radii, render, passes);
        let pass = match tree.clone() {
            Some(addrs) => down_the_tree(cluster, s, iteration, first_jobs, on, addrs).await?,
            None => Some(flat(cluster, s, iteration, first_jobs, on).await?),
        };
        let Some(mut pass) = pass else { continue };
        if divided {
            match share_points(cluster, s, (iteration, render), jobs, &pass.rows, tree).await? {
                Some(handed) => pass.handed = handed,
                // A worker was lost on the way: begun again without it.
                None => continue,
            }
        }
        return Ok(pass);
    }
}

/// One worker's rows as it answered them: the first row, their direct
/// light, and the radii their footprints gave (empty: none was chosen).
#[derive(Debug)]
pub struct LdRows {
    pub first: u32,
    pub rows: u32,
    pub ld: Vec<f32>,
    pub radii: Vec<f32>,
    /// A divided pass: the rows' visible points, to pass on unread.
    pub points: bytes::Bytes,
}

impl LdRows {
    /// `rows` rows from `first` of an image `width` wide, checked: the
    /// direct light, and radii only if the footprints choose them
    /// (`max`, their largest), each 0 (no visible point) or in (0, max].
    fn checked(
        (first, rows, width): (u32, u32, u32),
        ld: &[u8],
        (radii, points): (&[u8], &bytes::Bytes),
        (max, divided): (Option<f32>, bool),
    ) -> Result<LdRows, Fault> {
        if divided == points.is_empty() {
            return Err(Fault::data_loss(if divided {
                "no visible points for a divided camera pass"
            } else {
                "visible points that were not asked for"
            }));
        }
        let n = rows as usize * width as usize;
        let ld = codec::unpack_non_negative(ld, "direct light", n * 3)?;
        let radii = match max {
            _ if radii.is_empty() => Vec::new(),
            None => return Err(Fault::data_loss("radii that were not asked for")),
            Some(max) => {
                let r = codec::unpack_non_negative(radii, "radii", n)?;
                if let Some((i, v)) = r.iter().enumerate().find(|(_, v)| **v > max) {
                    return Err(Fault::data_loss(format!(
                        "the radius {v} of region {i} of row {first} on is past the largest, {max}"
                    )));
                }
                r
            }
        };
        Ok(LdRows {
            first,
            rows,
            ld,
            radii,
            points: points.clone(),
        })
    }
}

/// The largest radius a footprint gives, if footprints choose the radii.
fn footprint_max(s: &ProgressiveSettings) -> Option<f32> {
    s.iteration.footprint.map(|f| f.max)
}

/// The first batch of the worker of share `index`.
fn first_batch(jobs: &[(u64, u32)], index: usize) -> Option<pb::PhotonRange> {
    jobs.get(index)
        .map(|&(first, count)| pb::PhotonRange { first, count })
}

/// Every live worker called itself (no tree); the broadcast repeats
/// without a worker that fails.
async fn flat(
    cluster: &mut Cluster,
    s: &ProgressiveSettings,
    iteration: u64,
    jobs: &[(u64, u32)],
    (radii, render, passes): (&bytes::Bytes, u64, (Pass, Pass)),
) -> Result<CameraPass, ClusterError> {
    let scene_hash = cluster.scene_hash();
    let request = |share: Share| pb::IterationRequest {
        first_batch: first_batch(jobs, share.index as usize),
        ..iteration_request(
            s,
            (scene_hash, iteration, render),
            share,
            radii.clone(),
            passes,
        )
    };
    let (width, max) = (s.iteration.width, footprint_max(s));
    let divided = passes.0 == Pass::Divided;
    let call = move |mut client: Client, req: pb::IterationRequest| async move {
        let (first, rows) = (req.ld_first_row, req.ld_rows);
        let r = client.begin_iteration(req).await?.into_inner();
        let rows = LdRows::checked(
            (first, rows, width),
            &r.ld,
            (&r.radii, &r.points),
            (max, divided),
        )?;
        Ok((rows, 0, r.seconds))
    };
    let (rows, busy) = cluster
        .broadcast("camera pass", request, true, Requests::AsTheyAre, call)
        .await?;
    // Every share of the last broadcast answered (a failure repeats it).
    let handed = rows.len().min(jobs.len());
    Ok(CameraPass { rows, busy, handed })
}

/// What a root's answer must hold: every worker of its subtree with its
/// rows, each answered once, or left out (it or a relay above it).
struct Subtree {
    root: tree::Node,
    addrs: Arc<Vec<String>>,
    /// Address -> (first row, rows) of every worker in the subtree.
    rows: HashMap<String, (u32, u32)>,
    iteration: u64,
    width: u32,
    /// The largest radius of a footprint, if footprints choose radii.
    max: Option<f32>,
    /// The pass is divided (every answer brings its rows' points).
    divided: bool,
}

/// A root's answer, checked: every row's Ld (and radii) it brought, and
/// the workers it left out.
struct Answered {
    rows: Vec<LdRows>,
    left_out: Vec<String>,
}

impl Subtree {
    /// `root`'s subtree of the `addrs.len()` workers' shares of an image
    /// of `(width, height)`.
    fn new(
        root: &tree::Node,
        addrs: &Arc<Vec<String>>,
        (width, height): (u32, u32),
        iteration: u64,
        (max, divided): (Option<f32>, bool),
    ) -> Subtree {
        let count = addrs.len() as u32;
        let mut rows = HashMap::new();
        fn walk(
            n: &tree::Node,
            addrs: &[String],
            count: u32,
            height: u32,
            out: &mut HashMap<String, (u32, u32)>,
        ) {
            let (first, end) = Share {
                index: n.index as u32,
                count,
            }
            .rows(height);
            out.insert(addrs[n.index].clone(), (first, end - first));
            for c in &n.children {
                walk(c, addrs, count, height, out);
            }
        }
        walk(root, addrs, count, height, &mut rows);
        Subtree {
            root: root.clone(),
            addrs: addrs.clone(),
            rows,
            iteration,
            width,
            max,
            divided,
        }
    }

    /// `node`'s children as its request names them.
    pub(super) fn children(&self, node: &tree::Node, jobs: &[(u64, u32)]) -> Vec<pb::BeginChild> {
        node.children
            .iter()
            .map(|c| {
                let (first, rows) = self.rows[&self.addrs[c.index]];
                pb::BeginChild {
                    address: self.addrs[c.index].clone(),
                    ld_first_row: first,
                    ld_rows: rows,
                    first_batch: first_batch(jobs, c.index),
                    children: self.children(c, jobs),
                }
            })
            .collect()
    }

    /// `r`, the root's answer, checked against the subtree.
    fn check(&self, r: pb::IterationReply) -> Result<(Answered, f64), Fault> {
        if r.iteration != self.iteration {
            return Err(Fault::data_loss(format!(
                "answered iteration {} for {}",
                r.iteration, self.iteration
            )));
        }
        let root = &self.addrs[self.root.index];
        let mut seen: HashSet<&str> = HashSet::from([root.as_str()]);
        let unpack = |(first, rows): (u32, u32), ld: &[u8], radii: &[u8], points| {
            let on = (self.max, self.divided);
            LdRows::checked((first, rows, self.width), ld, (radii, points), on)
        };
        let mut got = vec![unpack(self.rows[root], &r.ld, &r.radii, &r.points)?];
        let mut seconds = r.seconds;
        for b in &r.below {
            let Some(&(first, rows)) = self.rows.get(&b.address) else {
                return Err(Fault::data_loss(format!(
                    "answered for {}, not below it",
                    b.address
                )));
            };
            if !seen.insert(b.address.as_str()) || (b.ld_first_row, b.ld_rows) != (first, rows) {
                return Err(Fault::data_loss(format!(
                    "answered for {} twice or for rows [{}, +{}), not [{first}, +{rows})",
                    b.address, b.ld_first_row, b.ld_rows
                )));
            }
            got.push(unpack((first, rows), &b.ld, &b.radii, &b.points)?);
            seconds += b.seconds;
        }
        let left: HashSet<&str> = r.left_out.iter().map(String::as_str).collect();
        if let Some(stray) = left
            .iter()
            .find(|a| !self.rows.contains_key(**a) || seen.contains(**a))
        {
            return Err(Fault::data_loss(format!(
                "left out {stray}, which it did not relay or which answered"
            )));
        }
        // Every worker answered, or it or a relay above it was left out.
        fn covered(
            n: &tree::Node,
            addrs: &[String],
            seen: &HashSet<&str>,
            left: &HashSet<&str>,
        ) -> Result<(), String> {
            let a = addrs[n.index].as_str();
            if left.contains(a) {
                return Ok(());
            }
            if !seen.contains(a) {
                return Err(a.to_string());
            }
            n.children
                .iter()
                .try_for_each(|c| covered(c, addrs, seen, left))
        }
        covered(&self.root, &self.addrs, &seen, &left)
            .map_err(|a| Fault::data_loss(format!("neither answered for {a} nor left it out")))?;
        Ok((
            Answered {
                rows: got,
                left_out: r.left_out,
            },
            seconds,
        ))
    }
}

/// `BeginIteration` to the tree's roots, each naming its subtree, radii
/// inline; `None` if the pass must be begun again: a root failed (the
/// cluster retired it or put it on probation) or left workers out (put on
/// probation here, like the take's).
async fn down_the_tree(
    cluster: &mut Cluster,
    s: &ProgressiveSettings,
    iteration: u64,
    jobs: &[(u64, u32)],
    (radii, render, passes): (&bytes::Bytes, u64, (Pass, Pass)),
    addrs: Vec<String>,
) -> Result<Option<CameraPass>, ClusterError> {
    let n = addrs.len();
    let top = tree::tree(n, s.coordinator_fan_in as usize, s.fan_in as usize);
    let addrs = Arc::new(addrs);
    let scene_hash = cluster.scene_hash();
    // A relay leaves out a child not back within 3/4 of this, rather than
    // miss it itself and lose its whole subtree.
    let deadline_ms = cluster.limit_ms("camera pass");
    let request = |share: Share| {
        let root = top.iter().find(|t| t.index == share.index as usize)?;
        let sub = Subtree::new(
            root,
            &addrs,
            (s.iteration.width, s.iteration.height),
            iteration,
            (footprint_max(s), passes.0 == Pass::Divided),
        );
        let req = pb::IterationRequest {
            first_batch: first_batch(jobs, root.index),
            children: sub.children(root, jobs),
            deadline_ms,
            ..iteration_request(
                s,
                (scene_hash, iteration, render),
                share,
                radii.clone(),
                passes,
            )
        };
        Some((req, sub))
    };
    let call = move |mut client: Client, (req, sub): (pb::IterationRequest, Subtree)| async move {
        let r = client.begin_iteration(req).await?.into_inner();
        let (answered, seconds) = sub.check(r)?;
        Ok((answered, 0, seconds))
    };
    let (got, busy) = cluster
        .broadcast_to("camera pass", request, false, Requests::AsTheyAre, call)
        .await?;
    let left_out: Vec<String> = got
        .iter()
        .flat_map(|a| a.left_out.iter().cloned())
        .collect();
    if got.len() < top.len() || !left_out.is_empty() {
        tracing::info!(
            roots = top.len(),
            answered = got.len(),
            left_out = left_out.len(),
            "the camera pass is begun again without the workers lost"
        );
        cluster.put_on_probation(&left_out);
        return Ok(None);
    }
    let rows = got.into_iter().flat_map(|a| a.rows).collect();
    Ok(Some(CameraPass {
        rows,
        busy,
        handed: n.min(jobs.len()),
    }))
}

#[cfg(test)]
#[path = "tests_camera.rs"]
mod tests;
