//! The radii of an iteration as they come down the aggregation tree
//! (`PassRadii`): each worker keeps the last radii passed to it, for the
//! `BeginIteration` that names them by hash, and passes them on to its
//! children. The coordinator then sends the radii (4 bytes a region) to
//! its roots only, not to every worker over its own link.

use super::relay::{Children, with_token};
use sppm_proto::pb;
use std::sync::Arc;
use std::time::Duration;
use tokio::sync::watch;
use tonic::Status;

/// Radii passed down: for which scene and iteration, their hash, and their
/// bytes as they travel (`IterationRequest.radii`).
#[derive(Clone, Debug, PartialEq)]
struct Passed {
    scene_hash: [u8; 32],
    iteration: u64,
    hash: [u8; 32],
    radii: bytes::Bytes,
}

/// The last radii passed to this worker.
#[derive(Clone)]
pub struct Radii {
    last: Arc<watch::Sender<Option<Passed>>>,
}

impl Default for Radii {
    fn default() -> Radii {
        Radii {
            last: Arc::new(watch::channel(None).0),
        }
    }
}

impl Radii {
    /// Keeps `radii`, the newest passed down.
    pub fn put(&self, scene_hash: [u8; 32], iteration: u64, radii: bytes::Bytes) {
        let hash = sppm_proto::codec::radii_hash(&radii);
        self.last.send_replace(Some(Passed {
            scene_hash,
            iteration,
            hash,
            radii,
        }));
    }

    /// A `BeginIteration` that names its radii by hash gets them as they
    /// came down the tree (waiting for them at most its `radii_wait_ms`).
    pub async fn fill(&self, req: &mut pb::IterationRequest) -> Result<(), Status> {
        if let Some(hash) = named(req)? {
            let scene = super::convert::scene_hash(&req.scene_hash)
                .map_err(|e| Status::invalid_argument(e.to_string()))?;
            let wait = Duration::from_millis(req.radii_wait_ms as u64);
            req.radii = self.wait(scene, req.iteration, hash, wait).await?;
        }
        Ok(())
    }

    /// The radii of `iteration` whose hash is `hash`, once passed down;
    /// ABORTED if they have not come within `wait` (a relay above lost or
    /// slow: the coordinator then sends them itself).
    pub async fn wait(
        &self,
        scene_hash: [u8; 32],
        iteration: u64,
        hash: [u8; 32],
        wait: Duration,
    ) -> Result<bytes::Bytes, Status> {
        let mut rx = self.last.subscribe();
        let got = tokio::time::timeout(
            wait,
            rx.wait_for(|p| {
                p.as_ref().is_some_and(|p| {
                    (p.scene_hash, p.iteration, p.hash) == (scene_hash, iteration, hash)
                })
            }),
        )
        .await;
        match got {
            Ok(Ok(p)) => Ok(p.as_ref().map(|p| p.radii.clone()).unwrap_or_default()),
            _ => Err(Status::aborted(format!(
                "the radii of iteration {iteration} did not come down the tree within {} ms",
                wait.as_millis()
            ))),
        }
    }
}

impl Radii {
    /// A `PassRadii`: keeps its radii and, unless `keep` (fault injection),
    /// passes them on to its children.
    pub fn receive(
        &self,
        r: pb::RadiiRequest,
        children: &Children,
        token: Option<&str>,
        keep: bool,
    ) -> Result<(), Status> {
        let hash = super::convert::scene_hash(&r.scene_hash)
            .map_err(|e| Status::invalid_argument(e.to_string()))?;
        if !keep {
            pass_on(children, &r, token);
        }
        self.put(hash, r.iteration, r.radii);
        Ok(())
    }
}

/// The hash `req` names its radii by, if they come down the tree (its
/// `radii` empty and `radii_hash` set).
pub fn named(req: &pb::IterationRequest) -> Result<Option<[u8; 32]>, Status> {
    if !req.radii.is_empty() || req.radii_hash.is_empty() {
        return Ok(None);
    }
    <[u8; 32]>::try_from(&req.radii_hash[..])
        .map(Some)
        .map_err(|_| {
            Status::invalid_argument(format!(
                "radii hash of {} bytes, not 32",
                req.radii_hash.len()
            ))
        })
}

/// Passes `req`'s radii on to each of its children with its own subtree,
/// all at once; a child that fails is logged (its `BeginIteration` gets
/// the radii from the coordinator instead).
pub fn pass_on(children: &Children, req: &pb::RadiiRequest, token: Option<&str>) {
    for child in &req.children {
        let msg = pb::RadiiRequest {
            scene_hash: req.scene_hash.clone(),
            iteration: req.iteration,
            radii: req.radii.clone(),
            children: child.children.clone(),
        };
        let call = with_token(msg, token).and_then(|r| Ok((children.client(&child.address)?, r)));
        let addr = child.address.clone();
        tokio::spawn(async move {
            let got = match call {
                Ok((mut client, r)) => client.pass_radii(r).await.map(|_| ()),
                Err(e) => Err(e),
            };
            if let Err(e) = got {
                tracing::warn!(child = %addr, error = %e, "passing the radii on failed");
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::super::tests::serve_with_scene_at;
    use sppm_proto::{codec, pb};

    /// Radii passed to a relay reach its child, whose `BeginIteration`
    /// names them by hash and begins as with the radii inline (the same
    /// photons then give the same partial); radii that never come are
    /// ABORTED after the wait; a hash of the wrong length is refused.
    #[tokio::test]
    async fn radii_come_down_the_tree_to_the_begin_that_names_them() {
        let (mut relay, _a, hash, _) = serve_with_scene_at().await;
        let (mut child, _b, _, child_addr) = serve_with_scene_at().await;
        let (mut alone, _c, _, _) = serve_with_scene_at().await;
        let radii = codec::pack_f32_zstd(&[0.2; 64]);
        let begin = pb::IterationRequest {
            scene_hash: hash.to_vec().into(),
            width: 8,
            height: 8,
            seed: 2,
            iteration: 3,
            camera_iteration: 3,
            ld_rows: 8,
            flux_exponent: -32,
            radii_hash: codec::radii_hash(&radii).to_vec().into(),
            radii_wait_ms: 5000,
            ..Default::default()
        };
        relay
            .pass_radii(pb::RadiiRequest {
                scene_hash: hash.to_vec().into(),
                iteration: 3,
                radii: radii.clone(),
                children: vec![pb::Relay {
                    address: child_addr.to_string(),
                    children: Vec::new(),
                }],
            })
            .await
            .unwrap();
        let got = child.begin_iteration(begin.clone()).await.unwrap();
        let inline = pb::IterationRequest {
            radii: radii.clone(),
            radii_hash: Default::default(),
            ..begin.clone()
        };
        let want = alone.begin_iteration(inline).await.unwrap();
        assert_eq!(got.into_inner().ld, want.into_inner().ld);
        let batch = pb::PhotonBatch {
            scene_hash: hash.to_vec().into(),
            iteration: 3,
            first: 0,
            count: 200,
            reply_sums: true,
        };
        let a = child
            .trace_photons(batch.clone())
            .await
            .unwrap()
            .into_inner();
        let b = alone.trace_photons(batch).await.unwrap().into_inner();
        assert_eq!(a.sums, b.sums, "the grid was built on other radii");
        // Radii of another hash never come.
        let other = pb::IterationRequest {
            radii_hash: [7u8; 32].to_vec().into(),
            radii_wait_ms: 50,
            ..begin.clone()
        };
        let e = child.begin_iteration(other).await.unwrap_err();
        assert_eq!(e.code(), tonic::Code::Aborted, "{}", e.message());
        let short = pb::IterationRequest {
            radii_hash: vec![1u8; 5].into(),
            ..begin
        };
        let e = child.begin_iteration(short).await.unwrap_err();
        assert_eq!(e.code(), tonic::Code::InvalidArgument, "{}", e.message());
    }
}
