//! Replay workers: a load generator for the coordinator, and labelled as
//! one (`sppm bench scaling --replay`). They speak the real `Worker`
//! service, but only the first iteration is traced, for real, once per
//! process by a real `WorkerService`: every row's direct light and the
//! partial of `photons` photons. After that every replay server answers
//! `BeginIteration` with its rows of that light (its first batch counted
//! as given), `TracePhotons` at once,
//! and `TakePartial` with the recorded sums under the photon ranges it was
//! given, adding up its children's as a relay of the aggregation tree does
//! (`relay`). The image they make means nothing (every partial is the same
//! sums); the messages, their sizes and what the coordinator does with
//! each are those of real workers tracing `photons` photons an iteration,
//! which is what the load test measures.

use super::{WorkerService, sppm::IterationJob, sppm::photon_batch, uncompressed};
use sppm_proto::iteration::RegionSums;
use sppm_proto::{codec, pb};
use std::sync::{Arc, Mutex};
use tonic::{Request, Response, Status};

/// What the real worker traced once.
struct Recording {
    width: usize,
    /// Every row's direct light, RGB.
    ld: Vec<f32>,
    /// Every region's radius as traced, if the request chose radii from
    /// footprints (else empty).
    radii: Vec<f32>,
    visible_points: u32,
    /// The sums of the first `photons` photons of the first iteration.
    partial: pb::PhotonPartial,
    /// Those sums decoded, and as messages cut into stripes (a count of
    /// stripes and its messages, made at its first take).
    arrays: RegionSums,
    stripes: Mutex<std::collections::HashMap<u32, Arc<Vec<pb::PhotonPartial>>>>,
}

impl Recording {
    /// Stripe `stripe` of `stripes` of the recorded partial's message.
    fn stripe(&self, stripe: u32, stripes: u32) -> Result<pb::PhotonPartial, Status> {
        let regions = self.ld.len() / 3;
        if codec::stripe_bounds(regions, stripe, stripes).is_none() {
            return Err(Status::invalid_argument("no such stripe"));
        }
        if stripes <= 1 {
            return Ok(self.partial.clone());
        }
        let cut = self
            .stripes
            .lock()
            .unwrap()
            .entry(stripes)
            .or_insert_with(|| {
                Arc::new(
                    (0..stripes)
                        .map(|k| {
                            let b = codec::stripe_bounds(regions, k, stripes).expect("k < stripes");
                            self.arrays.encode_stripe(b, self.partial.iteration, &[])
                        })
                        .collect(),
                )
            })
            .clone();
        Ok(cut[stripe as usize].clone())
    }
}

/// What the servers of one process share.
pub struct Shared {
    real: WorkerService,
    photons: u32,
    recording: tokio::sync::OnceCell<Recording>,
    /// For relaying: connections to other replay servers, and the token.
    children: super::relay::Children,
    token: Option<String>,
}

impl Shared {
    /// `photons`: how many photons of the first iteration the recorded
    /// partial sums (what each replay worker pretends to trace).
    pub fn new(photons: u32, token: Option<String>) -> Arc<Shared> {
        Arc::new(Shared {
            real: WorkerService::default(),
            photons,
            recording: tokio::sync::OnceCell::new(),
            children: Default::default(),
            token,
        })
    }

    /// The recording, made from `r` (the first `BeginIteration` any server
    /// received) if there is none yet.
    async fn recording(&self, r: &pb::IterationRequest) -> Result<&Recording, Status> {
        use pb::worker_server::Worker;
        self.recording
            .get_or_try_init(|| async {
                let grid = IterationJob::try_from(r)
                    .map_err(|e| Status::invalid_argument(e.to_string()))?
                    .settings;
                let all = pb::IterationRequest {
                    ld_first_row: 0,
                    ld_rows: grid.height,
                    // Its photons are traced below, all of them.
                    first_batch: None,
                    ..r.clone()
                };
                let begun = self.real.begin_iteration(Request::new(all)).await?;
                let begun = begun.into_inner();
                let pixels = grid.width as usize * grid.height as usize;
                let ld = codec::unpack_non_negative(&begun.ld, "direct light", pixels * 3)
                    .map_err(|e| Status::internal(e.to_string()))?;
                let radii = codec::unpack_non_negative(&begun.radii, "radii", pixels)
                    .or_else(|e| {
                        if begun.radii.is_empty() {
                            Ok(Vec::new())
                        } else {
                            Err(e)
                        }
                    })
                    .map_err(|e| Status::internal(e.to_string()))?;
                let batch = 1 << 14;
                for first in (0..self.photons).step_by(batch as usize) {
                    let count = batch.min(self.photons - first);
                    let req = pb::PhotonBatch {
                        scene_hash: r.scene_hash.clone(),
                        iteration: r.iteration,
                        first: first as u64,
                        count,
                        reply_sums: false,
                    };
                    self.real.trace_photons(Request::new(req)).await?;
                }
                let take = pb::PartialRequest {
                    scene_hash: r.scene_hash.clone(),
                    iteration: r.iteration,
                    ..Default::default()
                };
                let partial = self.real.take_partial(Request::new(take)).await?;
                let partial = partial.into_inner();
                let arrays = RegionSums::decode(&partial, pixels)
                    .map_err(|e| Status::internal(e.to_string()))?;
                tracing::info!(
                    photons = self.photons,
                    "replay: recorded the first iteration's direct light and partial"
                );
                Ok(Recording {
                    width: grid.width as usize,
                    ld,
                    radii,
                    visible_points: begun.visible_points,
                    partial,
                    arrays,
                    stripes: Default::default(),
                })
            })
            .await
    }
}

/// A replay server's current iteration, the photon ranges it was given
/// since its last take, and that take's round and ranges (as a real
/// worker's, every stripe of a round is served from one take).
#[derive(Default)]
struct Book {
    iteration: u64,
    given: Vec<(u64, u32)>,
    taken: Option<(u32, Vec<(u64, u32)>)>,
}

/// One replay server: the shared recording, and its book.
#[derive(Clone)]
pub struct ReplayService {
    shared: Arc<Shared>,
    book: Arc<Mutex<Book>>,
}

impl ReplayService {
    pub fn new(shared: Arc<Shared>) -> ReplayService {
        ReplayService {
            shared,
            book: Default::default(),
        }
    }

    /// Stripe `stripe` of `stripes` of the recorded partial, for
    /// `iteration`, covering `ranges` (no sums for no photons, as a real
    /// worker).
    fn partial(
        &self,
        iteration: u64,
        ranges: &[(u64, u32)],
        (stripe, stripes): (u32, u32),
    ) -> Result<pb::PhotonPartial, Status> {
        let rec = self
            .shared
            .recording
            .get()
            .ok_or_else(|| Status::failed_precondition("no iteration begun here"))?;
        if ranges.is_empty() {
            return Ok(pb::PhotonPartial {
                iteration,
                ..Default::default()
            });
        }
        Ok(pb::PhotonPartial {
            iteration,
            ranges: ranges
                .iter()
                .map(|&(first, count)| pb::PhotonRange { first, count })
                .collect(),
            ..rec.stripe(stripe, stripes)?
        })
    }
}

fn only_sppm<T>() -> Result<Response<T>, Status> {
    Err(Status::unimplemented(
        "a replay worker (a load generator) serves SPPM iterations only",
    ))
}

#[tonic::async_trait]
impl pb::worker_server::Worker for ReplayService {
    async fn hello(
        &self,
        req: Request<pb::HelloRequest>,
    ) -> Result<Response<pb::HelloReply>, Status> {
        self.shared.real.hello(req).await
    }

    async fn load_scene(
        &self,
        req: Request<pb::LoadSceneRequest>,
    ) -> Result<Response<pb::SceneInfo>, Status> {
        self.shared.real.load_scene(req).await
    }

    async fn begin_iteration(
        &self,
        req: Request<pb::IterationRequest>,
    ) -> Result<Response<pb::IterationReply>, Status> {
        let mut r = req.into_inner();
        let children = std::mem::take(&mut r.children);
        // Checked as a real worker checks it (the radii included).
        let job =
            IterationJob::try_from(&r).map_err(|e| Status::invalid_argument(e.to_string()))?;
        let own = async {
            let rec = self.shared.recording(&r).await?;
            let (w, h) = (job.settings.width as usize, job.settings.height as usize);
            if w != rec.width || rec.ld.len() != rec.width * h * 3 {
                return Err(Status::failed_precondition(
                    "a replay worker replays one image size",
                ));
            }
            let rows = job.ld_rows.start as usize * rec.width * 3
                ..job.ld_rows.end as usize * rec.width * 3;
            *self.book.lock().unwrap() = Book {
                iteration: r.iteration,
                given: job.first_batch.into_iter().collect(),
                ..Default::default()
            };
            let regions =
                job.ld_rows.start as usize * rec.width..job.ld_rows.end as usize * rec.width;
            // The radii chosen at the first iteration, while the request
            // still has regions without one in these rows.
            let unset = job
                .radii
                .get(regions.clone())
                .is_some_and(|r| r.contains(&0.0));
            let radii = match rec.radii.get(regions) {
                Some(r) if unset => codec::pack_f32(r),
                _ => Default::default(),
            };
            Ok(pb::IterationReply {
                iteration: r.iteration,
                ld: codec::pack_f32(&rec.ld[rows]),
                radii,
                visible_points: rec.visible_points,
                seconds: 0.0,
                // A divided pass: no points of its own to share (the
                // replay traces nothing), but a well-formed answer.
                points: if job.divided {
                    super::points::encode(&[]).into()
                } else {
                    Default::default()
                },
                ..Default::default()
            })
        };
        if children.is_empty() {
            return Ok(uncompressed(own.await?));
        }
        // A relay of the tree, as a real worker relays.
        let token = self.shared.token.as_deref();
        let (own, got) = tokio::join!(own, self.shared.children.begin(&r, &children, token));
        Ok(uncompressed(super::begin_relay::gather(
            own?, &children, got,
        )))
    }

    async fn share_visible_points(
        &self,
        req: Request<pb::SharedPoints>,
    ) -> Result<Response<pb::PointsShared>, Status> {
        let mut r = req.into_inner();
        let children = std::mem::take(&mut r.children);
        let job =
            super::SharedJob::try_from(&r).map_err(|e| Status::invalid_argument(e.to_string()))?;
        let own = async {
            let mut book = self.book.lock().unwrap();
            if book.iteration != r.iteration {
                return Err(Status::failed_precondition(
                    "that iteration is not begun here",
                ));
            }
            book.given.extend(job.first_batch);
            Ok(pb::PointsShared {
                iteration: r.iteration,
                ..Default::default()
            })
        };
        if children.is_empty() {
            return Ok(Response::new(own.await?));
        }
        let token = self.shared.token.as_deref();
        let (own, got) = tokio::join!(own, self.shared.children.share(&r, &children, token));
        Ok(Response::new(super::begin_relay::gather_shared(
            own?, &children, got,
        )))
    }

    async fn trace_photons(
        &self,
        req: Request<pb::PhotonBatch>,
    ) -> Result<Response<pb::PhotonsTraced>, Status> {
        let (_, iteration, first, count) =
            photon_batch(req.get_ref()).map_err(|e| Status::invalid_argument(e.to_string()))?;
        let sums = if req.get_ref().reply_sums {
            Some(self.partial(iteration, &[(first, count)], (0, 1))?)
        } else {
            let mut book = self.book.lock().unwrap();
            if book.iteration != iteration {
                return Err(Status::failed_precondition(format!(
                    "iteration {iteration} is not current here"
                )));
            }
            book.given.push((first, count));
            None
        };
        Ok(uncompressed(pb::PhotonsTraced {
            iteration,
            first,
            count,
            seconds: 0.0,
            sums,
            // Every photon seen: `--photon-sampler auto` keeps the
            // uniform photons the replayed iteration was traced with.
            visible: count as u64,
        }))
    }

    async fn take_partial(
        &self,
        req: Request<pb::PartialRequest>,
    ) -> Result<Response<pb::PhotonPartial>, Status> {
        let r = req.into_inner();
        let iteration = r.iteration;
        let ranges = {
            let mut book = self.book.lock().unwrap();
            if book.iteration != iteration {
                return Err(Status::failed_precondition(format!(
                    "iteration {iteration} is not current here"
                )));
            }
            let b = &mut *book;
            super::take::take_round(&mut b.taken, r.round, iteration, || {
                let mut given = std::mem::take(&mut b.given);
                given.sort_unstable();
                Ok(given)
            })?
        };
        let own = self.partial(iteration, &ranges, (r.stripe, r.stripes))?;
        if r.children.is_empty() {
            return Ok(uncompressed(own));
        }
        // A relay, as a real worker is one: the children's partials (other
        // replay servers) added to ours.
        let regions = self
            .shared
            .recording
            .get()
            .map_or(0, |rec| rec.ld.len() / 3);
        let bounds = codec::stripe_bounds(regions, r.stripe, r.stripes)
            .ok_or_else(|| Status::invalid_argument("no such stripe"))?;
        let children = self
            .shared
            .children
            .take(&r, &r.children, self.shared.token.as_deref());
        let children = children.await;
        let sum = tokio::task::spawn_blocking(move || {
            super::relay::add_up(own, children, regions, bounds)
        })
        .await
        .map_err(|e| Status::internal(format!("adding partials failed: {e}")))??;
        Ok(uncompressed(sum))
    }

    async fn render_tile(
        &self,
        _: Request<pb::TileRequest>,
    ) -> Result<Response<pb::TileResult>, Status> {
        only_sppm()
    }

    async fn trace_photon_map(
        &self,
        _: Request<pb::PhotonMapBatch>,
    ) -> Result<Response<pb::StoredPhotons>, Status> {
        only_sppm()
    }

    async fn load_photon_maps(
        &self,
        _: Request<pb::PhotonMaps>,
    ) -> Result<Response<pb::PhotonMapsInfo>, Status> {
        only_sppm()
    }

    async fn irradiance_records(
        &self,
        _: Request<pb::TileRequest>,
    ) -> Result<Response<pb::RecordBatch>, Status> {
        only_sppm()
    }

    async fn add_irradiance_records(
        &self,
        _: Request<pb::RecordLevel>,
    ) -> Result<Response<pb::RecordLevelReply>, Status> {
        only_sppm()
    }
}
