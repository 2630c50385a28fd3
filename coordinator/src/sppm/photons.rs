//! Step 3 of an SPPM / PPM iteration on the coordinator: the seeded photon
//! jobs, to whichever worker is free; every worker's partial taken (up the
//! aggregation tree, in stripes of regions, each up a tree of its own);
//! and the photons held to exactly once in every stripe, tracing again
//! whatever is lacking and taking out whatever came twice.

use super::partial::{CheckedPartial, Coverage, HeldRange, pieces};
use crate::cluster::{Client, Cluster, ClusterError, Fault, Requests, Share, tree};
use crate::settings::ProgressiveSettings;
use sppm_proto::{codec, pb};
use std::sync::Arc;
use std::time::Instant;

/// What the photon pass gives the merge.
pub struct PhotonPass {
    pub partials: Vec<CheckedPartial>,
    /// Sums to take out of `partials` (photons two of them brought).
    pub minus: Vec<CheckedPartial>,
    /// The workers' own seconds: tracing, and summing their partials.
    pub busy: f64,
    pub jobs: usize,
    pub trace_wall: f64,
    pub take_wall: f64,
    pub check_wall: f64,
    /// Photon ranges traced apart: brought twice, or lacking in some
    /// stripes only.
    pub apart_ranges: usize,
}

/// The `TracePhotons` of photons `[first, first + count)`; with
/// `reply_sums` their sums come back in the answer.
pub fn batch_request(
    scene_hash: [u8; 32],
    iteration: u64,
    (first, count): (u64, u32),
    reply_sums: bool,
) -> pb::PhotonBatch {
    pb::PhotonBatch {
        scene_hash: scene_hash.to_vec().into(),
        iteration,
        first,
        count,
        reply_sums,
    }
}

/// Photons `ranges` of `iteration` traced again, each batch's sums in its
/// answer (not added to any partial).
async fn trace_apart(
    cluster: &mut Cluster,
    iteration: u64,
    scene_hash: [u8; 32],
    total: u64,
    pixels: usize,
    ranges: Vec<(u64, u32)>,
) -> Result<(Vec<CheckedPartial>, f64), ClusterError> {
    let call = move |mut client: Client, (first, count): (u64, u32)| async move {
        let req = batch_request(scene_hash, iteration, (first, count), true);
        let r = client.trace_photons(req).await?.into_inner();
        let sums = r.sums.unwrap_or_default();
        let p = CheckedPartial::check(&sums, iteration, total, pixels)?;
        if p.ranges != [(first, count)] {
            return Err(Fault::data_loss(format!(
                "answered photons {:?} for [{first}, +{count})",
                p.ranges
            )));
        }
        Ok((p, count as u64, r.seconds))
    };
    cluster
        .run_jobs("photon batch", ranges, call, Arc::new(|_| {}))
        .await
}

/// `pieces` as jobs of at most `batch` photons.
pub fn jobs_of(pieces: &[HeldRange], batch: u64) -> Vec<(u64, u32)> {
    pieces
        .iter()
        .flat_map(|&((start, end), _)| {
            (start..end)
                .step_by(batch as usize)
                .map(move |first| (first, batch.min(end - first) as u32))
        })
        .collect()
}

/// A stripe's partial as taken: its stripe, the partial, the seconds its
/// check took, the children its relay left out, the workers' seconds.
type TakenStripe = (usize, CheckedPartial, f64, Vec<String>, f64);

/// What tracing photons apart, and taking partials, need of the iteration.
struct PassContext {
    iteration: u64,
    scene_hash: [u8; 32],
    total: u64,
    pixels: usize,
    batch: u64,
    bounds: Arc<Vec<(u32, u32)>>,
    /// One stripe: the whole image.
    whole: bool,
}

impl PassContext {
    /// Take `round` of every live worker's partial, in `stripes` stripes:
    /// past `coordinator_fan_in` workers each stripe comes up a tree of
    /// relays of its own. Each stripe's partial, checked, as (stripe,
    /// partial, seconds its check took, the children its relay left out,
    /// the workers' seconds), and the workers' seconds summing them.
    async fn take(
        &self,
        cluster: &mut Cluster,
        s: &ProgressiveSettings,
        round: u32,
        stripes: usize,
    ) -> Result<(Vec<TakenStripe>, f64), ClusterError> {
        // Past `coordinator_fan_in` workers, the partials come up a tree
        // of relays, one tree per stripe.
        let addrs = cluster.relay_addrs().unwrap_or_default();
        let trees = tree::striped(
            addrs.len(),
            s.coordinator_fan_in as usize,
            s.fan_in as usize,
            stripes,
        );
        let request = |share: Share| -> Option<Vec<(usize, Vec<pb::Relay>)>> {
            let i = share.index as usize;
            if addrs.is_empty() {
                return Some((0..stripes).map(|k| (k, Vec::new())).collect());
            }
            let roots: Vec<_> = trees
                .iter()
                .enumerate()
                .filter_map(|(k, t)| {
                    let n = t.iter().find(|n| n.index == i)?;
                    Some((k, tree::children(n, &addrs)))
                })
                .collect();
            (!roots.is_empty()).then_some(roots)
        };
        // A relay leaves out a child not back within 3/4 of this, rather
        // than miss it itself and lose its whole subtree.
        let deadline_ms = cluster.limit_ms("photon partial");
        let bounds_ = self.bounds.clone();
        let (scene_hash, iteration) = (self.scene_hash, self.iteration);
        let (total, pixels) = (self.total, self.pixels);
        let take = move |client: Client, asks: Vec<(usize, Vec<pb::Relay>)>| {
            let bounds = bounds_.clone();
            async move {
                // A root of several stripes' trees: all of them at once.
                let calls = asks.into_iter().map(|(k, children)| {
                    let mut client = client.clone();
                    let bounds = bounds.clone();
                    async move {
                        let req = pb::PartialRequest {
                            scene_hash: scene_hash.to_vec().into(),
                            iteration,
                            children,
                            deadline_ms,
                            round,
                            stripe: k as u32,
                            stripes: stripes as u32,
                        };
                        let r = client.take_partial(req).await?.into_inner();
                        let t = Instant::now();
                        let p = CheckedPartial::check_in(&r, iteration, total, pixels, bounds[k])?;
                        Ok::<_, Fault>((k, p, t.elapsed().as_secs_f64(), r.left_out, r.seconds))
                    }
                });
                let got = futures::future::try_join_all(calls).await?;
                let seconds = got.iter().map(|g| g.4).sum();
                Ok((got, 0, seconds))
            }
        };
        let (got, summing) = cluster
            .broadcast_to("photon partial", request, false, Requests::AsTheyAre, take)
            .await?;
        Ok((got.into_iter().flatten().collect(), summing))
    }

    /// `pieces` traced apart in jobs, each job's sums cut to every stripe
    /// its piece names (as often as it names it), as (stripe, partial).
    async fn trace(
        &self,
        cluster: &mut Cluster,
        pieces: &[HeldRange],
        pass: &mut PhotonPass,
        what: &str,
    ) -> Result<Vec<(usize, CheckedPartial)>, ClusterError> {
        let ranges = jobs_of(pieces, self.batch);
        tracing::info!(iteration = self.iteration, ranges = ranges.len(), "{what}");
        pass.apart_ranges += ranges.len();
        let (s, t) = (self.scene_hash, self.total);
        let (apart, seconds) =
            trace_apart(cluster, self.iteration, s, t, self.pixels, ranges).await?;
        pass.busy += seconds;
        let mut out = Vec::new();
        for p in apart {
            let (first, count) = p.ranges[0];
            let end = first + count as u64;
            let piece = pieces.iter().find(|q| q.0.0 <= first && end <= q.0.1);
            for &k in piece.map_or(&[][..], |q| &q.1[..]) {
                let arrays = if self.whole {
                    p.arrays.clone()
                } else {
                    p.arrays.stripe(self.bounds[k])
                };
                let ranges = p.ranges.clone();
                out.push((k, CheckedPartial { ranges, arrays }));
            }
        }
        Ok(out)
    }
}

/// Stripes of a partial taken flat from each of `workers` workers: the
/// `take_stripes` of a round shared out, at least one a worker.
pub fn flat_stripes(take_stripes: u32, workers: usize) -> usize {
    (take_stripes as usize / workers.max(1)).max(1)
}

/// The seeded photons of `iteration` in jobs of `s.batch`, to whichever
/// worker is free; each worker adds its jobs to its own partial. Then
/// every live worker's partial is taken, in `s.take_stripes` stripes when
/// a tree carries them, and each stripe accepted for the photons it does
/// not hold yet. Photons no stripe holds (a worker lost with its partial,
/// a partial refused) are traced again as jobs and taken; photons only
/// some stripes lack (a relay of one stripe's tree lost) are traced apart
/// and added to those stripes; photons a stripe holds twice are traced
/// apart and taken out of it. Until every stripe holds every photon of
/// the iteration exactly once. Jobs of `batch` photons; the camera pass
/// handed out `handed` (as first batches), so they are not sent again
/// unless a take lacks them.
pub async fn photon_pass(
    cluster: &mut Cluster,
    s: &ProgressiveSettings,
    iteration: u64,
    batch: u64,
    handed: &[(u64, u32)],
) -> Result<PhotonPass, ClusterError> {
    let pixels = s.iteration.width as usize * s.iteration.height as usize;
    let total = s.photons_per_iteration;
    let scene_hash = cluster.scene_hash();
    let top = s.coordinator_fan_in as usize;
    let stripes = stripe_count(cluster, s, top);
    let whole = stripes == 1;
    let bounds: Arc<Vec<(u32, u32)>> = Arc::new(
        (0..stripes)
            .map(|k| codec::stripe_bounds(pixels, k as u32, stripes as u32).expect("k < stripes"))
            .collect(),
    );
    let mut coverage = vec![Coverage::default(); stripes];
    let mut pass = PhotonPass {
        partials: Vec::new(),
        minus: Vec::new(),
        busy: 0.0,
        jobs: 0,
        trace_wall: 0.0,
        take_wall: 0.0,
        check_wall: 0.0,
        apart_ranges: 0,
    };
    let apart = PassContext {
        iteration,
        scene_hash,
        total,
        pixels,
        batch,
        bounds: bounds.clone(),
        whole,
    };
    for round in 0u32.. {
        let lacking: Vec<(usize, u64, u64)> = coverage
            .iter()
            .enumerate()
            .flat_map(|(k, c)| c.missing(total).into_iter().map(move |(a, b)| (k, a, b)))
            .collect();
        if lacking.is_empty() {
            break;
        }
        let (everywhere, some): (Vec<HeldRange>, Vec<HeldRange>) = pieces(&lacking)
            .into_iter()
            .partition(|p| p.1.len() == stripes);
        // Photons only some stripes lack: their sums, traced apart, go to
        // those stripes alone.
        if !some.is_empty() {
            let t0 = Instant::now();
            let what = "photons some stripes lack are traced apart and added to those stripes";
            for (k, p) in apart.trace(cluster, &some, &mut pass, what).await? {
                if coverage[k].accept(&p.ranges) {
                    pass.partials.push(p);
                }
            }
            pass.take_wall += t0.elapsed().as_secs_f64();
        }
        if everywhere.is_empty() {
            continue;
        }
        // Photons no stripe holds: traced as jobs (again, after round 0,
        // where those handed out with the camera pass are out already).
        let mut jobs = jobs_of(&everywhere, batch);
        if round == 0 {
            jobs.retain(|j| !handed.contains(j));
        }
        pass.jobs += jobs.len();
        let t0 = Instant::now();
        let traced = trace_batches(cluster, scene_hash, iteration, jobs).await?;
        pass.trace_wall += t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let (got, summing) = apart.take(cluster, s, round, stripes).await?;
        pass.busy += traced + summing;
        let left_out: Vec<String> = got.iter().flat_map(|g| g.3.iter().cloned()).collect();
        cluster.put_on_probation(&left_out);
        let mut twice: Vec<(usize, u64, u64)> = Vec::new();
        for (k, p, checked, _, _) in got {
            pass.check_wall += checked;
            let (fresh, dup) = coverage[k].admit(&p.ranges);
            if fresh.is_empty() {
                continue;
            }
            twice.extend(dup.iter().map(|&(f, c)| (k, f, f + c as u64)));
            pass.partials.push(p);
        }
        // Photons a stripe's partial brought a second time (a straggler's
        // copy that both workers finished): traced again apart, once for
        // all the stripes that hold them twice, and taken out of each,
        // exactly, since the sums are integers.
        if !twice.is_empty() {
            let what =
                "a partial repeats photons already merged: they are traced apart and taken out";
            let cut = apart
                .trace(cluster, &pieces(&twice), &mut pass, what)
                .await?;
            pass.minus.extend(cut.into_iter().map(|(_, p)| p));
        }
        pass.take_wall += t0.elapsed().as_secs_f64();
    }
    Ok(pass)
}

/// How many stripes each partial is taken in this pass. Up a tree, every
/// partial in `take_stripes` stripes.
fn stripe_count(cluster: &Cluster, s: &ProgressiveSettings, top: usize) -> usize {
    // Taken flat, each worker's partial crosses one link whole anyway, but
    // in stripes it is encoded on the worker, and decoded here, on several
    // cores at once, where whole it was one thread's work while the rest
    // idled (benches/HISTORY.md, "The serial gaps of one machine's
    // iteration": with the outputs written at once, the idle core time of a
    // default render fell by a quarter); at most `take_stripes` calls a
    // round in all.
    match cluster.relay_addrs() {
        Some(a) if tree::has_relays(a.len(), top, s.fan_in as usize) => {
            s.take_stripes.max(1) as usize
        }
        _ => flat_stripes(s.take_stripes, cluster.live()),
    }
}

/// Traces the photon batches `jobs` as jobs on the cluster (each worker
/// adds them to its partial); returns the workers' own seconds.
async fn trace_batches(
    cluster: &mut Cluster,
    scene_hash: [u8; 32],
    iteration: u64,
    jobs: Vec<(u64, u32)>,
) -> Result<f64, ClusterError> {
    let call = move |mut client: Client, (first, count): (u64, u32)| async move {
        let req = batch_request(scene_hash, iteration, (first, count), false);
        let r = client.trace_photons(req).await?.into_inner();
        if (r.iteration, r.first, r.count) != (iteration, first, count) {
            return Err(Fault::data_loss(format!(
                "answered batch ({}, {}, {}) for ({iteration}, {first}, {count})",
                r.iteration, r.first, r.count
            )));
        }
        Ok(((), count as u64, r.seconds))
    };
    let (_, traced) = cluster
        .run_jobs("photon batch", jobs, call, Arc::new(|_| {}))
        .await?;
    Ok(traced)
}

#[cfg(test)]
#[test]
fn flat_takes_share_out_the_stripes_of_a_round() {
    assert_eq!(flat_stripes(16, 1), 16);
    assert_eq!(flat_stripes(16, 2), 8);
    assert_eq!(flat_stripes(16, 5), 3);
    assert_eq!(flat_stripes(16, 64), 1);
    assert_eq!(flat_stripes(1, 1), 1);
    assert_eq!(flat_stripes(16, 0), 16);
}
