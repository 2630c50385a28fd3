//! `--photon-sampler auto` (the default): which photons a render traces,
//! decided by its first iteration. Iteration 0's photons are uniform;
//! once they are traced (its visible points are on every worker), its
//! first [`PROBE_PHOTONS`] photons are traced again apart, on one worker,
//! and the share of them that deposited into at least one visible point
//! (Hachisuka and Jensen 2011's visibility V(u) = 1, counted by the worker)
//! decides the rest of the render: below [`CHAINS_BELOW`], the adaptive
//! photon chains from iteration 1 on; else uniform photons throughout.
//!
//! The share is a function of (seed, iteration 0's points) alone, so the
//! decision, and the image, are the same for any number of workers and
//! any fault; it is kept in the checkpoint ([`Regions::probe`]), so a
//! resumed render goes on as it decided.
//!
//! [`Regions::probe`]: super::Regions::probe

use crate::cluster::{Client, Cluster, ClusterError, Fault};
use std::sync::Arc;

/// Photons the probe traces (or all of iteration 0's, if fewer): at a
/// share of 3.7% its binomial standard error is 0.07 points.
pub const PROBE_PHOTONS: u64 = 1 << 16;

/// The chains are chosen where fewer than 1 in 27 uniform photons (3.7%)
/// are seen in iteration 0 (whose radii are the largest, so its share is
/// the render's highest). Measured at equal time (BENCHMARKS.md, "Adaptive
/// photons"), the 8x8 block error of uniform photons over the chains',
/// against the probe's share at 256 pixels wide, seeds 1 and 2: 2.2x at
/// 0.94-0.99% (sun-window), 1.51-1.55x at 3.04-3.14% (wide-window),
/// 0.96-0.97x at 4.36-4.44% (glossy-spheres), 1.12x, inside the host's
/// noise, at 4.9-5.0% (door-ajar), 0.85x at 13.2-13.7% (two-rooms),
/// 0.98-1.02x at 42-46% (cornell-box, caustic, sharp-caustic). The line
/// lies between the last scene where the chains win outside the noise
/// and the first where they do not, at the geometric mean of 3.1% and
/// 4.4%: 6.6 and 7.8 of the probe's standard errors (0.085 points at
/// 256 x 192's 49,152 photons) from the two.
pub const CHAINS_BELOW: (u64, u64) = (1, 27);

/// What the probe counted: photons traced, and those seen.
#[derive(Clone, Copy, Debug, PartialEq, Eq, bincode::Encode, bincode::Decode)]
pub struct Probe {
    pub photons: u64,
    pub visible: u64,
}

impl Probe {
    /// Whether the render goes on with the chains (exact: integers).
    pub fn chains(&self) -> bool {
        self.visible.saturating_mul(CHAINS_BELOW.1) < self.photons.saturating_mul(CHAINS_BELOW.0)
    }

    /// The share seen, for people.
    pub fn share(&self) -> f64 {
        self.visible as f64 / self.photons.max(1) as f64
    }

    /// The decision in words, for the log.
    pub fn describe(&self) -> String {
        let (n, d) = CHAINS_BELOW;
        format!(
            "--photon-sampler auto: {:.2}% of iteration 0's first {} uniform photons reached a visible point ({} {:.1}%): {}",
            100.0 * self.share(),
            self.photons,
            if self.chains() { "below" } else { "not below" },
            100.0 * n as f64 / d as f64,
            if self.chains() {
                "adaptive photon chains from iteration 1"
            } else {
                "uniform photons"
            }
        )
    }
}

/// Traces iteration 0's first `min(total, PROBE_PHOTONS)` photons apart
/// on a live worker (another, if that one fails) and counts those seen.
pub async fn probe(cluster: &mut Cluster, total: u64) -> Result<Probe, ClusterError> {
    let scene_hash = cluster.scene_hash();
    let photons = total.min(PROBE_PHOTONS);
    let call = move |mut client: Client, count: u32| async move {
        let req = super::photons::batch_request(scene_hash, 0, (0, count), true);
        let r = client.trace_photons(req).await?.into_inner();
        if r.iteration != 0 || r.first != 0 || r.count != count || r.visible > count as u64 {
            return Err(Fault::data_loss(format!(
                "answered {} photons seen of [{}, +{}) of iteration {} for the first {count} of iteration 0",
                r.visible, r.first, r.count, r.iteration
            )));
        }
        Ok((r.visible, count as u64, r.seconds))
    };
    let (seen, _) = cluster
        .run_jobs(
            "visibility probe",
            vec![photons as u32],
            call,
            Arc::new(|_| {}),
        )
        .await?;
    Ok(Probe {
        photons,
        visible: seen[0],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_chains_are_chosen_below_one_in_twenty_seven_exactly() {
        let p = |visible| Probe {
            photons: 65536,
            visible,
        };
        // 65536 / 27 = 2427.3
        assert!(p(0).chains());
        assert!(p(2427).chains());
        assert!(!p(2428).chains());
        assert!(!p(65536).chains());
        assert!(
            !Probe {
                photons: 0,
                visible: 0
            }
            .chains(),
            "no photons: no evidence for the chains"
        );
        assert!(
            p(655)
                .describe()
                .contains("1.00% of iteration 0's first 65536")
        );
        assert!(
            p(655)
                .describe()
                .contains("adaptive photon chains from iteration 1")
        );
        assert!(
            p(30000)
                .describe()
                .contains("(not below 3.7%): uniform photons")
        );
    }
}
