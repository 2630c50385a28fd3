//! Steps 1-2 of an SPPM / PPM iteration on the coordinator: every live
//! worker makes the iteration's visible points with the current radii
//! and returns the direct light of its share of the rows. With a tree,
//! the radii go down it (`PassRadii`) rather than once per worker over
//! the coordinator's link. Each worker's request carries its first photon
//! job (`first_batch`), which it traces once its own grid is ready.

use super::Regions;
use super::run::iteration_request;
use crate::cluster::{Client, Cluster, ClusterError, Requests, Share, tree};
use crate::settings::ProgressiveSettings;
use sppm_proto::{codec, pb};
use std::collections::HashMap;

/// The longest a worker waits for radii to come down the tree (ms).
const RADII_WAIT_MAX_MS: u128 = 10_000;

/// The radii on their way down a tree: their hash, how long a worker
/// waits for them, and each worker's relay (for those below a root).
struct Down {
    hash: [u8; 32],
    wait_ms: u32,
    /// Worker address -> the address of the relay that passes it the radii;
    /// a worker of the tree that is not in it is a root.
    parent: HashMap<String, String>,
    /// The workers that get them down the tree (the others inline).
    members: std::collections::HashSet<String>,
}

/// What the camera pass gives the iteration: each worker's rows of direct
/// light, the workers' own seconds, and the photon jobs handed out with it.
pub struct CameraPass {
    pub ld: Vec<(u32, Vec<f32>)>,
    pub busy: f64,
    /// Jobs `jobs[..handed]` went out as first batches, one a worker.
    pub handed: usize,
}

/// Every live worker's camera pass; each returns the Ld of its share of
/// the rows. The cluster repeats the broadcast without a worker that
/// fails, so every row's Ld is counted exactly once. A worker whose radii
/// did not come down the tree gets them inline at once, and its relay is
/// passed no more radii to pass on. The worker of share k is handed
/// `jobs[k]` (if there is one) to trace as its first batch: the jobs of
/// the last broadcast's shares are the ones handed out (a broadcast
/// repeated begins the iteration again on every worker, emptying its
/// partial).
pub async fn camera_pass(
    cluster: &mut Cluster,
    s: &ProgressiveSettings,
    regions: &Regions,
    iteration: u64,
    jobs: &[(u64, u32)],
) -> Result<CameraPass, ClusterError> {
    // Compressed once for every worker, and sent as it is.
    let radii = codec::pack_f32_zstd(&regions.radii_f32());
    let scene_hash = cluster.scene_hash();
    let down = pass_radii_down(cluster, s, iteration, &radii);
    let addrs: Vec<String> = cluster.live_addrs();
    let request = |share: Share| {
        // Repeated without a worker that failed, the shares move: those
        // requests carry the radii inline.
        let addr =
            (share.count as usize == addrs.len()).then(|| addrs[share.index as usize].clone());
        let first_batch = jobs
            .get(share.index as usize)
            .map(|&(first, count)| pb::PhotonRange { first, count });
        let (mut req, parent) = match (&down, addr) {
            (Some(d), Some(addr)) if d.members.contains(&addr) => {
                let mut r = iteration_request(s, scene_hash, iteration, share, Default::default());
                r.radii_hash = d.hash.to_vec().into();
                r.radii_wait_ms = d.wait_ms;
                (r, d.parent.get(&addr).cloned())
            }
            _ => (
                iteration_request(s, scene_hash, iteration, share, radii.clone()),
                None,
            ),
        };
        req.first_batch = first_batch;
        (req, parent)
    };
    let width = s.width;
    let whole = radii.clone();
    let call = move |mut client: Client, (req, parent): (pb::IterationRequest, Option<String>)| {
        let radii = whole.clone();
        async move {
            let (first, rows) = (req.ld_first_row, req.ld_rows);
            let mut lost = None;
            let r = match client.begin_iteration(req.clone()).await {
                // The radii did not come down the tree (a relay above is
                // lost or slow): sent to this worker as they are.
                Err(e) if e.code() == tonic::Code::Aborted && req.radii.is_empty() => {
                    tracing::info!(error = %e.message(), "the radii go to a worker directly");
                    lost = parent;
                    let again = pb::IterationRequest { radii, ..req };
                    client.begin_iteration(again).await?
                }
                r => r?,
            };
            let r = r.into_inner();
            let n = rows as usize * width as usize * 3;
            let ld = codec::unpack_non_negative(&r.ld, "direct light", n)?;
            Ok((((first, ld), lost), 0, r.seconds))
        }
    };
    let (got, busy) = cluster
        .broadcast("camera pass", request, true, Requests::AsTheyAre, call)
        .await?;
    // Every share of the last broadcast answered (a failure repeats it).
    let handed = got.len().min(jobs.len());
    let mut ld = Vec::with_capacity(got.len());
    for (rows, lost) in got {
        if let Some(relay) = lost {
            cluster.pass_it_no_radii(&relay);
        }
        ld.push(rows);
    }
    Ok(CameraPass { ld, busy, handed })
}

/// With a tree, the radii go to its roots, which pass them down
/// (`PassRadii`): the coordinator's link then carries C copies, not one
/// per worker. The tree holds the live workers but those that lost radii
/// before (they get them inline). Returns their hash, how long a worker
/// waits for them (a quarter of the camera pass's deadline, at most 10 s)
/// before it asks us instead, and who passes them to whom; `None`: every worker gets
/// them from us.
fn pass_radii_down(
    cluster: &Cluster,
    s: &ProgressiveSettings,
    iteration: u64,
    radii: &bytes::Bytes,
) -> Option<Down> {
    cluster.relay_addrs()?;
    let (clients, addrs): (Vec<Client>, Vec<String>) = cluster
        .live_clients()
        .into_iter()
        .zip(cluster.live_addrs())
        .filter(|(_, a)| !cluster.passes_no_radii(a))
        .unzip();
    let (c, f) = (s.coordinator_fan_in as usize, s.fan_in as usize);
    if !tree::has_relays(addrs.len(), c, f) {
        return None;
    }
    let top = tree::tree(addrs.len(), c, f);
    let mut parent = HashMap::new();
    fn walk(n: &tree::Node, addrs: &[String], parent: &mut HashMap<String, String>) {
        for c in &n.children {
            parent.insert(addrs[c.index].clone(), addrs[n.index].clone());
            walk(c, addrs, parent);
        }
    }
    for n in &top {
        walk(n, &addrs, &mut parent);
        let req = pb::RadiiRequest {
            scene_hash: cluster.scene_hash().to_vec().into(),
            iteration,
            radii: radii.clone(),
            children: tree::children(n, &addrs),
        };
        let mut client = clients[n.index].clone();
        tokio::spawn(async move {
            if let Err(e) = client.pass_radii(req).await {
                tracing::warn!(error = %e, "passing the radii down failed; the workers ask for them");
            }
        });
    }
    // A quarter of the camera pass's deadline, but at most 10 s: before
    // any camera pass has ended the adaptive deadline is 300 s, and a
    // relay lost then would hold its children that long.
    let wait = (cluster.limit("camera pass").as_millis() / 4).clamp(1, RADII_WAIT_MAX_MS);
    Some(Down {
        hash: codec::radii_hash(radii),
        wait_ms: wait as u32,
        parent,
        members: addrs.into_iter().collect(),
    })
}
