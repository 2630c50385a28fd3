//! The photon-mapping state of a worker and its RPCs' wire conversions:
//! the current photon maps (by id) and the irradiance records received so
//! far, level by level.

use super::convert::{RequestError, camera_settings, scene_hash, tile_frame};
use crate::integrators::Tile;
use crate::integrators::pm::cache::{self, LEVELS, Record, RecordSet};
use crate::integrators::pm::{self, Maps, Photon, PhotonMap, PmSettings, Term};
use crate::scene::Scene;
use glam::Vec3;
use sppm_proto::codec::{self, CodecError, WirePhoton, WireRecord};
use sppm_proto::pb;
use std::sync::{Arc, Mutex};
use tonic::Status;

/// Largest photon batch accepted.
pub const MAX_MAP_BATCH: u32 = 1 << 24;
/// Largest k of a radiance estimate.
pub const MAX_K: u32 = 10_000;
/// Most final-gather rays per point.
pub const MAX_GATHER: u32 = 1 << 16;

/// Why a photon-mapping request was refused; becomes `INVALID_ARGUMENT`.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum PmRequestError {
    #[error(transparent)]
    Request(#[from] RequestError),
    #[error("maps_id must be 32 bytes, got {0}")]
    MapsId(usize),
    #[error("pm_k {0} is not within 1..={MAX_K}")]
    K(u32),
    #[error("pm_max_radius {0} is not a positive finite length")]
    Radius(f32),
    #[error("final_gather {0} is not within 1..={MAX_GATHER}")]
    Gather(u32),
    #[error("irradiance_cache a = {0} is not within (0, 10]")]
    CacheQuality(f32),
    #[error("pm_term {0} is unknown")]
    Term(i32),
    #[error("cache_level {0} is not below {LEVELS}")]
    Level(u32),
    #[error("photon count {0} is not within 1..={MAX_MAP_BATCH}")]
    Count(u32),
    #[error(transparent)]
    Packed(#[from] CodecError),
}

/// A stored photon on the wire.
fn wire_photon(p: &Photon) -> WirePhoton {
    WirePhoton {
        position: p.p.to_array(),
        power: p.power.to_array(),
        direction: p.wi.to_array(),
    }
}

fn photon(w: WirePhoton) -> Photon {
    Photon {
        p: Vec3::from(w.position),
        wi: Vec3::from(w.direction),
        power: Vec3::from(w.power),
    }
}

/// An irradiance record on the wire.
fn wire_record(r: &Record) -> WireRecord {
    WireRecord {
        position: r.p.to_array(),
        normal: r.n.to_array(),
        irradiance: r.e.to_array(),
        radius: r.r,
        rotational: r.rot.map(|g| g.to_array()),
        translational: r.trans.map(|g| g.to_array()),
    }
}

fn record(w: WireRecord) -> Record {
    Record {
        p: Vec3::from(w.position),
        n: Vec3::from(w.normal),
        e: Vec3::from(w.irradiance),
        r: w.radius,
        rot: w.rotational.map(Vec3::from),
        trans: w.translational.map(Vec3::from),
    }
}

/// A checked photon-mapping tile (or irradiance-record) request.
#[derive(Clone, Copy, Debug)]
pub struct PmTileJob {
    pub scene_hash: [u8; 32],
    pub maps_id: [u8; 32],
    pub settings: PmSettings,
    pub tile: Tile,
    pub level: u32,
}

fn maps_id(b: &[u8]) -> Result<[u8; 32], PmRequestError> {
    b.try_into().map_err(|_| PmRequestError::MapsId(b.len()))
}

impl TryFrom<&pb::TileRequest> for PmTileJob {
    type Error = PmRequestError;

    fn try_from(r: &pb::TileRequest) -> Result<Self, Self::Error> {
        if r.integrator != pb::TileIntegrator::Pm as i32 {
            return Err(RequestError::Integrator(r.integrator).into());
        }
        let (scene_hash, tile, lens) = tile_frame(r)?;
        if !(1..=MAX_K).contains(&r.pm_k) {
            return Err(PmRequestError::K(r.pm_k));
        }
        if !(r.pm_max_radius.is_finite() && r.pm_max_radius > 0.0) {
            return Err(PmRequestError::Radius(r.pm_max_radius));
        }
        if !(1..=MAX_GATHER).contains(&r.final_gather) {
            return Err(PmRequestError::Gather(r.final_gather));
        }
        if let Some(a) = r.irradiance_cache
            && !(a > 0.0 && a <= 10.0)
        {
            return Err(PmRequestError::CacheQuality(a));
        }
        if r.cache_level >= LEVELS {
            return Err(PmRequestError::Level(r.cache_level));
        }
        let term = match pb::PmTerm::try_from(r.pm_term) {
            Ok(pb::PmTerm::All) => Term::All,
            Ok(pb::PmTerm::Direct) => Term::Direct,
            Ok(pb::PmTerm::Caustic) => Term::Caustic,
            Ok(pb::PmTerm::Indirect) => Term::Indirect,
            Err(_) => return Err(PmRequestError::Term(r.pm_term)),
        };
        Ok(PmTileJob {
            scene_hash,
            maps_id: maps_id(&r.maps_id)?,
            settings: PmSettings {
                camera: camera_settings(r, lens),
                k: r.pm_k,
                max_radius: r.pm_max_radius,
                final_gather: r.final_gather,
                direct: r.pm_direct,
                cache: r.irradiance_cache,
                term,
            },
            tile,
            level: r.cache_level,
        })
    }
}

fn invalid(e: impl std::fmt::Display) -> Status {
    Status::invalid_argument(e.to_string())
}

struct Current {
    scene_hash: [u8; 32],
    maps_id: [u8; 32],
    maps: Arc<Maps>,
    info: pb::PhotonMapsInfo,
    /// Ward's a, the levels received and their records.
    cache: Option<(f32, u32, Arc<RecordSet>)>,
}

#[derive(Clone, Default)]
pub struct PmState {
    current: Arc<Mutex<Option<Current>>>,
}

impl PmState {
    /// Pass 1: trace a batch of photons and return what they stored.
    pub async fn trace(
        &self,
        scene: Arc<Scene>,
        r: &pb::PhotonMapBatch,
    ) -> Result<pb::StoredPhotons, Status> {
        if !(1..=MAX_MAP_BATCH).contains(&r.count) {
            return Err(invalid(PmRequestError::Count(r.count)));
        }
        let start = std::time::Instant::now();
        let (seed, depth, first, count, global) = (r.seed, r.max_depth, r.first, r.count, r.global);
        let b = tokio::task::spawn_blocking(move || {
            pm::trace_map_batch(&scene, seed, depth, first, count, global)
        })
        .await
        .map_err(|e| Status::internal(format!("photon pass failed: {e}")))?;
        let bytes = |v: &[Photon]| {
            let mut out = Vec::new();
            codec::pack_photons(&v.iter().map(wire_photon).collect::<Vec<_>>(), &mut out);
            bytes::Bytes::from(out)
        };
        Ok(pb::StoredPhotons {
            first,
            count,
            direct: bytes(&b.direct),
            caustic: bytes(&b.caustic),
            indirect: bytes(&b.indirect),
            seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// Makes `r`'s maps current, building their trees (once per id).
    pub async fn load(&self, r: pb::PhotonMaps) -> Result<pb::PhotonMapsInfo, Status> {
        let scene_hash = scene_hash(&r.scene_hash).map_err(invalid)?;
        let id = maps_id(&r.maps_id).map_err(invalid)?;
        if let Some(c) = &*self.current.lock().unwrap()
            && c.maps_id == id
        {
            return Ok(c.info);
        }
        let start = std::time::Instant::now();
        let decode = |name: &'static str, b: &[u8]| {
            codec::unpack_photons(b, name)
                .map(|v| v.into_iter().map(photon).collect::<Vec<_>>())
                .map_err(|e| invalid(PmRequestError::Packed(e)))
        };
        let mut global = decode("global_direct", &r.global_direct)?;
        global.extend(decode("global_caustic", &r.global_caustic)?);
        let indirect = decode("global_indirect", &r.global_indirect)?;
        global.extend(&indirect);
        let caustic = decode("caustic", &r.caustic)?;
        let (ge, ce, want_indirect) = (r.global_emitted, r.caustic_emitted, r.indirect_map);
        let maps = tokio::task::spawn_blocking(move || -> Result<Maps, pm::MapError> {
            Ok(Maps {
                global: PhotonMap::build(global, ge)?,
                caustic: PhotonMap::build(caustic, ce)?,
                indirect: match want_indirect {
                    true => Some(PhotonMap::build(indirect, ge)?),
                    false => None,
                },
            })
        })
        .await
        .map_err(|e| Status::internal(format!("building the photon maps failed: {e}")))?
        .map_err(|e| Status::resource_exhausted(e.to_string()))?;
        let info = pb::PhotonMapsInfo {
            global_photons: maps.global.len() as u64,
            caustic_photons: maps.caustic.len() as u64,
            bytes: maps.memory_bytes() as u64,
            build_seconds: start.elapsed().as_secs_f64(),
        };
        *self.current.lock().unwrap() = Some(Current {
            scene_hash,
            maps_id: id,
            maps: Arc::new(maps),
            info,
            cache: None,
        });
        Ok(info)
    }

    /// The current maps and the records of the first `levels` levels for
    /// `job` (all levels for a tile that uses the cache).
    fn state(
        &self,
        job: &PmTileJob,
        levels: Option<u32>,
    ) -> Result<(Arc<Maps>, Option<Arc<RecordSet>>), Status> {
        let guard = self.current.lock().unwrap();
        let c = guard
            .as_ref()
            .filter(|c| c.maps_id == job.maps_id && c.scene_hash == job.scene_hash)
            .ok_or_else(|| {
                Status::failed_precondition("photon maps not loaded: call LoadPhotonMaps first")
            })?;
        let Some(want) = levels.or_else(|| job.settings.cache.map(|_| LEVELS)) else {
            return Ok((c.maps.clone(), None));
        };
        let a = job.settings.cache.unwrap_or_default();
        match &c.cache {
            _ if want == 0 => Ok((c.maps.clone(), Some(Arc::new(RecordSet::new(vec![], a))))),
            Some((ca, have, set)) if *ca == a && *have == want => {
                Ok((c.maps.clone(), Some(set.clone())))
            }
            _ => Err(Status::failed_precondition(format!(
                "irradiance cache: this worker does not have exactly levels 0..{want} for a = {a}"
            ))),
        }
    }

    /// A tile of integrator PM.
    pub async fn render(
        &self,
        scene: Arc<Scene>,
        job: PmTileJob,
    ) -> Result<(Vec<f32>, u64), Status> {
        let (maps, cache) = self.state(&job, None)?;
        let (mut guard, cancel) = super::CancelOnDrop::new();
        let tile = tokio::task::spawn_blocking(move || {
            let cache = cache.as_deref();
            pm::render_tile_until(&scene, &maps, cache, &job.settings, job.tile, &cancel)
        })
        .await
        .map_err(|e| Status::internal(format!("tile rendering failed: {e}")))?;
        guard.disarm();
        tile.ok_or_else(|| Status::cancelled("the tile's call was cancelled"))
    }

    /// One level's records of a tile.
    pub async fn records(
        &self,
        scene: Arc<Scene>,
        job: PmTileJob,
    ) -> Result<pb::RecordBatch, Status> {
        if job.settings.cache.is_none() {
            return Err(invalid("IrradianceRecords needs irradiance_cache"));
        }
        let start = std::time::Instant::now();
        let (maps, done) = self.state(&job, Some(job.level))?;
        let done = done.expect("a cache was asked for");
        let (records, candidates) = tokio::task::spawn_blocking(move || {
            let n = cache::candidates(job.tile, job.level).len();
            let r = cache::level_records(&scene, &maps, &job.settings, &done, job.tile, job.level);
            (r, n)
        })
        .await
        .map_err(|e| Status::internal(format!("irradiance records failed: {e}")))?;
        let mut bytes = Vec::new();
        codec::pack_records(
            &records.iter().map(wire_record).collect::<Vec<_>>(),
            &mut bytes,
        );
        let t = job.tile;
        Ok(pb::RecordBatch {
            x0: t.x0,
            y0: t.y0,
            x1: t.x1,
            y1: t.y1,
            level: job.level,
            records: bytes.into(),
            candidates: candidates as u32,
            seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// Appends a level's records; a level already held is acknowledged.
    pub async fn add_records(&self, r: pb::RecordLevel) -> Result<pb::RecordLevelReply, Status> {
        let id = maps_id(&r.maps_id).map_err(invalid)?;
        if r.level >= LEVELS {
            return Err(invalid(PmRequestError::Level(r.level)));
        }
        if !(r.a > 0.0 && r.a <= 10.0) {
            return Err(invalid(PmRequestError::CacheQuality(r.a)));
        }
        let new: Vec<Record> = codec::unpack_records(&r.records, "records")
            .map_err(|e| invalid(PmRequestError::Packed(e)))?
            .into_iter()
            .map(record)
            .collect();
        let mut guard = self.current.lock().unwrap();
        let c = guard
            .as_mut()
            .filter(|c| c.maps_id == id)
            .ok_or_else(|| Status::failed_precondition("photon maps not loaded"))?;
        let (have, old) = match &c.cache {
            Some((a, have, set)) if *a == r.a => (*have, set.records.clone()),
            _ => (0, Vec::new()),
        };
        if r.level < have {
            let n = c.cache.as_ref().map_or(0, |(_, _, s)| s.records.len());
            return Ok(pb::RecordLevelReply { records: n as u32 });
        }
        if r.level > have {
            return Err(Status::failed_precondition(format!(
                "irradiance cache: level {} sent before level {have}",
                r.level
            )));
        }
        let mut all = old;
        all.extend(new);
        let n = all.len();
        c.cache = Some((r.a, have + 1, Arc::new(RecordSet::new(all, r.a))));
        Ok(pb::RecordLevelReply { records: n as u32 })
    }
}
