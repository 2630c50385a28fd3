//! The gRPC `Worker` service: a cache of loaded scenes keyed by content
//! hash, and tile rendering handed to the integrators on blocking threads.
//! No light transport here: only checking, caching and calling.

mod begin_relay;
mod cache;
mod convert;
mod job;
mod join;
mod pm;
pub mod points;
mod pt;
pub mod relay;
pub mod replay;
mod server;
mod sppm;
mod take;

pub use convert::RequestError;
pub use join::{JoinError, JoinOptions, join, join_and_follow};
pub use pm::{PmRequestError, PmTileJob};
pub use pt::TileJob;
pub use server::{ServeOptions, run, run_replay};
pub use sppm::{IterationJob, SharedJob, SppmRequestError, photon_batch};

use crate::scene::Scene;
use sppm_proto::pb;
use sppm_proto::{NUMERICS_VERSION, PROTOCOL_VERSION};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use tonic::{Request, Response, Status};

/// The service state.
#[derive(Clone, Default)]
pub struct WorkerService {
    cache: Arc<Mutex<cache::Cache>>,
    /// Held while a scene is built: one at a time, so that many requests
    /// at once cost one scene's memory beside the cache's, and a scene
    /// asked for twice is built once.
    loading: Arc<tokio::sync::Mutex<()>>,
    sppm: sppm::SppmState,
    pm: pm::PmState,
    corrupt_deltas: bool,
    /// Connections to the children of an aggregation tree, and the token
    /// to present to them (the render's, which this worker serves with).
    children: relay::Children,
    token: Option<Arc<str>>,
    /// Fault injection for tests: exit once the children's partials are
    /// taken, before answering (a relay killed mid-iteration).
    exit_after_relaying: bool,
    /// Fault injection for tests: the first partial taken from this worker
    /// waits this long first (a stalled child of a relay).
    stall_first_partial: Arc<Mutex<Option<std::time::Duration>>>,
    /// Fault injection for tests: the first `BeginIteration` this worker
    /// gets waits this long first (a stalled child of a relay).
    stall_first_begin: Arc<Mutex<Option<std::time::Duration>>>,
    /// Fault injection for tests: what [`Inject`] says, the calls still
    /// to fail counting down.
    inject: Inject,
    calls_to_fail: Arc<std::sync::atomic::AtomicU32>,
    /// Calls of [`Inject::crash_on`]'s RPC so far.
    crash_calls: Arc<std::sync::atomic::AtomicU32>,
}

/// Faults a worker can be told to show, for tests of the coordinator's
/// rules (which faults rest a worker, which retire it).
#[derive(Clone, Copy, Debug, Default)]
pub struct Inject {
    /// The first this many photon batches and tiles fail as UNAVAILABLE.
    pub fail_first_calls: u32,
    /// Every `BeginIteration` is refused as invalid.
    pub refuse_begin: bool,
    /// `LoadScene` reports an infinite scene diameter.
    pub infinite_diameter: bool,
    /// `Hello` says this protocol version (a worker of another build).
    pub protocol: Option<u32>,
    /// `Hello` says this numerics version (a worker of another build).
    pub numerics: Option<u32>,
    /// The process exits at once when the n-th call (from 1) of this RPC
    /// arrives, without answering: a worker killed in the middle of that
    /// pass, at a point a test can choose.
    pub crash_on: Option<(Rpc, u32)>,
}

/// The RPCs of a pass that a test may crash a worker in ([`Inject::crash_on`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rpc {
    // Named as in proto/sppm.proto, and as `--crash-on` takes them.
    RenderTile,
    TracePhotonMap,
    IrradianceRecords,
    BeginIteration,
    ShareVisiblePoints,
    TracePhotons,
    TakePartial,
}

impl WorkerService {
    /// Exits the process if this call of `rpc` is the one to crash in.
    fn crash_point(&self, rpc: Rpc) {
        use std::sync::atomic::Ordering::SeqCst;
        if let Some((at, n)) = self.inject.crash_on
            && at == rpc
            && self.crash_calls.fetch_add(1, SeqCst) + 1 == n
        {
            eprintln!("sppm-worker: crashing in call {n} of {rpc:?}, as told");
            std::process::exit(137);
        }
    }

    /// An injected transient fault, while any are left to show.
    fn injected_failure(&self) -> Result<(), Status> {
        use std::sync::atomic::Ordering::SeqCst;
        let left = self
            .calls_to_fail
            .fetch_update(SeqCst, SeqCst, |n| n.checked_sub(1));
        match left {
            Ok(_) => Err(Status::unavailable("injected transient fault")),
            Err(_) => Ok(()),
        }
    }
}

fn info(hash: &[u8; 32], s: &Scene) -> pb::SceneInfo {
    pb::SceneInfo {
        scene_hash: hash.to_vec().into(),
        aspect_ratio: s.camera.aspect_ratio.unwrap_or(1.0),
        triangles: s.tris.len() as u32,
        emissive_triangles: s.lights.emitters.len() as u32,
        punctual_lights: s.lights.punctual.len() as u32,
        warnings: s.warnings.clone(),
        scene_diameter: (s.bounds.1 - s.bounds.0).length() as f64,
        light_power: s.lights.power(),
        pt_blind_spot: crate::integrators::pt::blind_spot(s).unwrap_or_default(),
    }
}

impl WorkerService {
    /// What `LoadScene` answers for `s` (as injected, in tests).
    fn info(&self, hash: &[u8; 32], s: &Scene) -> pb::SceneInfo {
        let mut reply = info(hash, s);
        if self.inject.infinite_diameter {
            reply.scene_diameter = f64::INFINITY;
        }
        reply
    }

    fn cached(&self, hash: &[u8; 32]) -> Option<Arc<Scene>> {
        self.cache.lock().unwrap().get(hash)
    }

    fn scene(&self, hash: &[u8; 32]) -> Result<Arc<Scene>, Status> {
        self.cached(hash)
            .ok_or_else(|| Status::failed_precondition("scene not loaded: call LoadScene first"))
    }

    fn insert(&self, hash: [u8; 32], scene: Arc<Scene>) {
        let mut c = self.cache.lock().unwrap();
        c.insert(hash, scene, cache::CACHE_SCENES, cache::CACHE_BYTES);
    }
}

#[tonic::async_trait]
impl pb::worker_server::Worker for WorkerService {
    async fn hello(
        &self,
        _: Request<pb::HelloRequest>,
    ) -> Result<Response<pb::HelloReply>, Status> {
        Ok(Response::new(pb::HelloReply {
            protocol_version: self.inject.protocol.unwrap_or(PROTOCOL_VERSION),
            numerics_version: self.inject.numerics.unwrap_or(NUMERICS_VERSION),
            threads: rayon::current_num_threads() as u32,
            worker_version: env!("CARGO_PKG_VERSION").into(),
        }))
    }

    async fn load_scene(
        &self,
        req: Request<pb::LoadSceneRequest>,
    ) -> Result<Response<pb::SceneInfo>, Status> {
        let req = req.into_inner();
        let hash = convert::scene_hash(&req.scene_hash)
            .map_err(|e| Status::invalid_argument(e.to_string()))?;
        if let Some(s) = self.cached(&hash) {
            return Ok(Response::new(self.info(&hash, &s)));
        }
        let Some(bundle) = req.bundle else {
            return Err(Status::not_found("scene not cached: send its bundle"));
        };
        if bundle.content_hash() != hash {
            return Err(Status::invalid_argument(
                "scene_hash does not match the bundle's content",
            ));
        }
        let _one = self.loading.lock().await;
        if let Some(s) = self.cached(&hash) {
            return Ok(Response::new(self.info(&hash, &s)));
        }
        let scene = tokio::task::spawn_blocking(move || Scene::from_bundle(&bundle))
            .await
            .map_err(|e| Status::internal(format!("scene loading failed: {e}")))?
            .map_err(|e| Status::invalid_argument(e.to_string()))?;
        let scene = Arc::new(scene);
        tracing::info!(scene = %scene.name, triangles = scene.tris.len(), "scene loaded");
        let reply = self.info(&hash, &scene);
        self.insert(hash, scene);
        Ok(Response::new(reply))
    }

    async fn render_tile(
        &self,
        req: Request<pb::TileRequest>,
    ) -> Result<Response<pb::TileResult>, Status> {
        self.crash_point(Rpc::RenderTile);
        self.injected_failure()?;
        let req = req.into_inner();
        let start = std::time::Instant::now();
        let (tile, spp) = ((req.x0, req.y0, req.x1, req.y1), req.spp);
        let invalid = |e: String| Status::invalid_argument(e);
        // An unknown integrator is refused by the path tracer's conversion.
        let (rgb, dropped) = match pb::TileIntegrator::try_from(req.integrator) {
            Ok(pb::TileIntegrator::Pm) => {
                let job = PmTileJob::try_from(&req).map_err(|e| invalid(e.to_string()))?;
                let scene = self.scene(&job.scene_hash)?;
                self.pm.render(scene, job).await?
            }
            _ => {
                let job = TileJob::try_from(&req).map_err(|e| invalid(e.to_string()))?;
                let scene = self.scene(&job.scene_hash)?;
                pt::render(scene, job).await?
            }
        };
        if dropped > 0 {
            tracing::warn!(dropped, "non-finite samples dropped");
        }
        let (x0, y0, x1, y1) = tile;
        Ok(Response::new(pb::TileResult {
            x0,
            y0,
            x1,
            y1,
            rgb: sppm_proto::codec::pack_f32(&rgb),
            samples: (x1 - x0) as u64 * (y1 - y0) as u64 * spp as u64,
            seconds: start.elapsed().as_secs_f64(),
        }))
    }

    async fn trace_photon_map(
        &self,
        req: Request<pb::PhotonMapBatch>,
    ) -> Result<Response<pb::StoredPhotons>, Status> {
        self.crash_point(Rpc::TracePhotonMap);
        let req = req.into_inner();
        let hash = convert::scene_hash(&req.scene_hash)
            .map_err(|e| Status::invalid_argument(e.to_string()))?;
        let scene = self.scene(&hash)?;
        Ok(Response::new(self.pm.trace(scene, &req).await?))
    }

    async fn load_photon_maps(
        &self,
        req: Request<pb::PhotonMaps>,
    ) -> Result<Response<pb::PhotonMapsInfo>, Status> {
        Ok(Response::new(self.pm.load(req.into_inner()).await?))
    }

    async fn irradiance_records(
        &self,
        req: Request<pb::TileRequest>,
    ) -> Result<Response<pb::RecordBatch>, Status> {
        self.crash_point(Rpc::IrradianceRecords);
        let job = PmTileJob::try_from(req.get_ref())
            .map_err(|e| Status::invalid_argument(e.to_string()))?;
        let scene = self.scene(&job.scene_hash)?;
        Ok(Response::new(self.pm.records(scene, job).await?))
    }

    async fn add_irradiance_records(
        &self,
        req: Request<pb::RecordLevel>,
    ) -> Result<Response<pb::RecordLevelReply>, Status> {
        Ok(Response::new(self.pm.add_records(req.into_inner()).await?))
    }

    async fn begin_iteration(
        &self,
        req: Request<pb::IterationRequest>,
    ) -> Result<Response<pb::IterationReply>, Status> {
        self.crash_point(Rpc::BeginIteration);
        let mut req = req.into_inner();
        stall_once(&self.stall_first_begin, "BeginIteration").await;
        if self.inject.refuse_begin {
            return Err(Status::invalid_argument("injected refusal"));
        }
        let children = std::mem::take(&mut req.children);
        let job =
            IterationJob::try_from(&req).map_err(|e| Status::invalid_argument(e.to_string()))?;
        let scene = self.scene(&job.scene_hash)?;
        if children.is_empty() {
            return Ok(uncompressed(self.sppm.begin(scene, job).await?));
        }
        // A relay: the children begin at once, while our own pass is traced.
        let (own, got) = tokio::join!(
            self.sppm.begin(scene, job),
            self.children.begin(&req, &children, self.token.as_deref())
        );
        Ok(uncompressed(begin_relay::gather(own?, &children, got)))
    }

    async fn share_visible_points(
        &self,
        req: Request<pb::SharedPoints>,
    ) -> Result<Response<pb::PointsShared>, Status> {
        self.crash_point(Rpc::ShareVisiblePoints);
        let mut req = req.into_inner();
        let children = std::mem::take(&mut req.children);
        let job = SharedJob::try_from(&req).map_err(|e| Status::invalid_argument(e.to_string()))?;
        if children.is_empty() {
            return Ok(Response::new(self.sppm.share(job).await?));
        }
        // A relay: the same points on to the children, while our grid is built.
        let (own, got) = tokio::join!(
            self.sppm.share(job),
            self.children.share(&req, &children, self.token.as_deref())
        );
        Ok(Response::new(begin_relay::gather_shared(
            own?, &children, got,
        )))
    }

    async fn trace_photons(
        &self,
        req: Request<pb::PhotonBatch>,
    ) -> Result<Response<pb::PhotonsTraced>, Status> {
        self.crash_point(Rpc::TracePhotons);
        let (hash, iteration, first, count) = sppm::photon_batch(req.get_ref())
            .map_err(|e| Status::invalid_argument(e.to_string()))?;
        self.injected_failure()?;
        let traced = if req.get_ref().reply_sums {
            self.sppm.trace_apart(hash, iteration, first, count).await?
        } else {
            self.sppm.trace(hash, iteration, first, count).await?
        };
        Ok(uncompressed(traced))
    }

    async fn take_partial(
        &self,
        req: Request<pb::PartialRequest>,
    ) -> Result<Response<pb::PhotonPartial>, Status> {
        self.crash_point(Rpc::TakePartial);
        let r = req.into_inner();
        let hash = convert::scene_hash(&r.scene_hash)
            .map_err(|e| Status::invalid_argument(e.to_string()))?;
        let take = (r.round, r.stripe, r.stripes);
        let mut partial = if r.children.is_empty() {
            stall_once(&self.stall_first_partial, "partial").await;
            self.sppm.take(hash, r.iteration, take).await?
        } else {
            // A relay: the children's partials at once, while ours is taken.
            let regions = self.sppm.regions(hash, r.iteration)?;
            let bounds = sppm_proto::codec::stripe_bounds(regions, r.stripe, r.stripes)
                .ok_or_else(|| Status::invalid_argument("no such stripe"))?;
            let (own, children) = tokio::join!(
                self.sppm.take(hash, r.iteration, take),
                self.children.take(&r, &r.children, self.token.as_deref())
            );
            if self.exit_after_relaying {
                eprintln!("sppm-worker: exiting after relaying (fault injection)");
                std::process::exit(3);
            }
            let own = own?;
            tokio::task::spawn_blocking(move || relay::add_up(own, children, regions, bounds))
                .await
                .map_err(|e| Status::internal(format!("adding partials failed: {e}")))??
        };
        if self.corrupt_deltas {
            let mut regions = partial.regions.to_vec();
            if regions.len() >= 4 {
                regions[..4].copy_from_slice(&u32::MAX.to_le_bytes());
            }
            partial.regions = regions.into();
        }
        Ok(uncompressed(partial))
    }
}

/// Fault injection for tests: waits as long as `slot` says, the first time
/// only (a stalled call, `what`).
async fn stall_once(slot: &Mutex<Option<std::time::Duration>>, what: &str) {
    let stall = slot.lock().unwrap().take();
    if let Some(d) = stall {
        eprintln!(
            "sppm-worker: stalling this {what} {} ms (fault injection)",
            d.as_millis()
        );
        tokio::time::sleep(d).await;
    }
}

/// Raises its flag when dropped armed: held by a call's future while its
/// work runs on a blocking thread, so that a call whose caller is gone
/// (tonic drops the future when the stream is reset or the connection
/// closes, or the coordinator took another copy's answer) stops its work
/// at the next look at the flag, and its photons are not added.
pub(crate) struct CancelOnDrop(Arc<AtomicBool>, bool);

impl CancelOnDrop {
    /// The guard, armed, and the flag for the work.
    pub(crate) fn new() -> (CancelOnDrop, Arc<AtomicBool>) {
        let flag = Arc::new(AtomicBool::new(false));
        (CancelOnDrop(flag.clone(), true), flag)
    }

    /// The call is answered: dropping the guard no longer cancels.
    pub(crate) fn disarm(&mut self) {
        self.1 = false;
    }
}

impl Drop for CancelOnDrop {
    fn drop(&mut self) {
        if self.1 {
            self.0.store(true, Ordering::SeqCst);
        }
    }
}

#[cfg(test)]
mod tests;
#[cfg(test)]
mod tests_iteration;

/// A reply of photon sums or direct light, sent without zstd. Measured at
/// 512 x 512 (`cargo bench -p sppm-worker --bench partial`): a partial's
/// varints take 8-14 ms to encode and come to 9.0 MB, zstd on top would
/// save another 11% for 21 ms more; zstd of the former i64 layout took
/// 155 ms for 14.3 MB to 9.6 MB. Direct light is noisy f32s, which zstd
/// barely shrinks.
fn uncompressed<T>(reply: T) -> Response<T> {
    let mut r = Response::new(reply);
    r.disable_compression();
    r
}
