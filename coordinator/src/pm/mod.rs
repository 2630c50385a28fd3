//! Classic photon mapping, the coordinator's half: photon batches handed
//! out until each map has its photons, the maps assembled in batch order
//! and sent to every worker once, the irradiance cache's levels gathered
//! and sent back out, then tiles. Photons and records are opaque bytes
//! here: only their sizes are checked (the workers check their values).
//!
//! Why the maps are assembled here and shipped, rather than traced again
//! by every worker: shipping costs 28 bytes a photon on the wire once per
//! worker plus the tree build, while tracing them where they are needed
//! would cost every worker the whole photon pass (benches/HISTORY.md measures
//! both), and shipping lets the photon pass itself be shared out.

use crate::cluster::{Client, Cluster, ClusterError, Fault, Requests};
use crate::output::Image;
use crate::tiles::{self, Rect};
use sppm_proto::codec::{self, CACHE_LEVELS, PHOTON_BYTES, RECORD_BYTES};
use sppm_proto::pb;
use std::sync::Arc;
use std::time::Instant;

/// What a photon-mapping render needs beyond the tile template.
#[derive(Clone, Debug)]
pub struct PmRun {
    /// A `TileRequest` with the integrator's settings (no maps_id yet).
    pub template: pb::TileRequest,
    pub global_photons: u64,
    pub caustic_photons: u64,
    pub batch: u32,
    pub tile_size: u32,
}

/// What the photon pass and the maps cost, for the summary.
#[derive(Clone, Debug, Default)]
pub struct MapReport {
    pub global_photons: u64,
    pub global_emitted: u64,
    pub caustic_photons: u64,
    pub caustic_emitted: u64,
    /// Photons traced in all (some batches serve one map only).
    pub traced: u64,
    pub trace_seconds: f64,
    /// Bytes of one LoadPhotonMaps message, and the time to send it to
    /// every worker and have them build their trees.
    pub bytes_per_worker: u64,
    pub load_seconds: f64,
    /// Memory the maps and trees hold on a worker.
    pub worker_map_bytes: u64,
    pub records: u64,
    pub cache_seconds: f64,
    pub render_seconds: f64,
}

impl MapReport {
    /// One line for the summary.
    pub fn describe(&self) -> String {
        let mut s = format!(
            "photon maps: global {} photons from {} emitted, caustic {} from {} ({} traced in {:.2} s); {:.1} MB sent to each worker and built there in {:.2} s, {:.1} MB held; tiles {:.2} s",
            self.global_photons,
            self.global_emitted,
            self.caustic_photons,
            self.caustic_emitted,
            self.traced,
            self.trace_seconds,
            self.bytes_per_worker as f64 / 1e6,
            self.load_seconds,
            self.worker_map_bytes as f64 / 1e6,
            self.render_seconds
        );
        if self.records > 0 {
            s += &format!(
                "; irradiance cache {} records in {:.2} s",
                self.records, self.cache_seconds
            );
        }
        s
    }
}

/// One batch's stored photons, checked for size.
struct Stored {
    count: u32,
    direct: bytes::Bytes,
    caustic: bytes::Bytes,
    indirect: bytes::Bytes,
}

impl Stored {
    fn photons(b: &bytes::Bytes) -> u64 {
        (b.len() / PHOTON_BYTES) as u64
    }
    fn global(&self) -> u64 {
        Self::photons(&self.direct) + Self::photons(&self.caustic) + Self::photons(&self.indirect)
    }
}

fn check_stored(r: &pb::StoredPhotons, first: u64, count: u32) -> Result<(), Fault> {
    if r.first != first || r.count != count {
        return Err(Fault::data_loss(format!(
            "answered photons [{}, +{}) for [{first}, +{count})",
            r.first, r.count
        )));
    }
    for (name, b) in [
        ("direct", &r.direct),
        ("caustic", &r.caustic),
        ("indirect", &r.indirect),
    ] {
        let n = codec::entries(b, PHOTON_BYTES, name)?;
        // Each photon traced stores at most one photon per bounce; a batch
        // claiming more than 64 per photon traced is garbage.
        if n > count as usize * 64 {
            return Err(Fault::data_loss(format!(
                "sent {n} {name} photons for {count} traced"
            )));
        }
    }
    Ok(())
}

/// The smallest prefix of `batches` whose `count` reaches `target`.
fn prefix(batches: &[Stored], target: u64, count: impl Fn(&Stored) -> u64) -> Option<usize> {
    let mut sum = 0;
    for (i, b) in batches.iter().enumerate() {
        sum += count(b);
        if sum >= target {
            return Some(i + 1);
        }
    }
    None
}

/// Pass 1: batches until the global map has `global_photons` and the
/// caustic map `caustic_photons`. Each wave's size comes from the rates
/// seen so far; every decision depends on counts only, so the batches
/// (and the maps) are the same for any number of workers.
async fn photon_pass(
    cluster: &mut Cluster,
    run: &PmRun,
    notes: &mut Vec<String>,
) -> Result<(Vec<Stored>, usize, usize), ClusterError> {
    let t = &run.template;
    let mut batches: Vec<Stored> = Vec::new();
    let mut next = 0u64;
    let batch = run.batch as u64;
    let cap = 100 * (run.global_photons + run.caustic_photons).max(1);
    loop {
        let bg = prefix(&batches, run.global_photons, Stored::global);
        let bc = prefix(&batches, run.caustic_photons, |b| {
            Stored::photons(&b.caustic)
        });
        let caustic_seen: u64 = batches.iter().map(|b| Stored::photons(&b.caustic)).sum();
        if let (Some(g), Some(c)) = (bg, bc) {
            return Ok((batches, g, c));
        }
        if bg.is_some() && caustic_seen == 0 {
            notes.push(format!(
                "no photon reached a diffuse surface through specular ones in {next} emitted: the caustic map is empty"
            ));
            let n = batches.len();
            return Ok((batches, bg.unwrap_or(n), n));
        }
        if next >= cap {
            notes.push(format!(
                "stopped shooting at {next} photons: the maps have fewer photons than asked"
            ));
            let n = batches.len();
            return Ok((batches, bg.unwrap_or(n), bc.unwrap_or(n)));
        }
        // Photons still to emit for each unfilled map, at its rate so far
        // (one stored photon per emitted one before any is seen).
        let need = |have: u64, target: u64| -> u64 {
            let rate = if next > 0 && have > 0 {
                have as f64 / next as f64
            } else {
                1.0
            };
            ((target.saturating_sub(have)) as f64 / rate * 1.1) as u64
        };
        let global_have: u64 = batches.iter().map(Stored::global).sum();
        let mut photons = 0;
        if bg.is_none() {
            photons = need(global_have, run.global_photons);
        }
        if bc.is_none() {
            photons = photons.max(need(caustic_seen, run.caustic_photons));
        }
        let waves = photons
            .div_ceil(batch)
            .clamp(1, 4096)
            .min((cap - next).div_ceil(batch));
        let global = bg.is_none();
        let jobs: Vec<(u64, u32)> = (0..waves).map(|i| (next + i * batch, run.batch)).collect();
        next += waves * batch;
        let (hash, seed, depth) = (t.scene_hash.clone(), t.seed, t.max_depth);
        let call = move |mut client: Client, (first, count): (u64, u32)| {
            let req = pb::PhotonMapBatch {
                scene_hash: hash.clone(),
                seed,
                first,
                count,
                max_depth: depth,
                global,
            };
            async move {
                let r = client.trace_photon_map(req).await?.into_inner();
                check_stored(&r, first, count)?;
                let s = Stored {
                    count,
                    direct: r.direct,
                    caustic: r.caustic,
                    indirect: r.indirect,
                };
                Ok((s, count as u64, r.seconds))
            }
        };
        let (out, _) = cluster
            .run_jobs("photon-map batch", jobs, call, Arc::new(|_| {}))
            .await?;
        batches.extend(out);
    }
}

fn concat<'a>(parts: impl Iterator<Item = &'a bytes::Bytes>) -> bytes::Bytes {
    let mut out = Vec::new();
    for p in parts {
        out.extend_from_slice(p);
    }
    out.into()
}

/// Renders `run` on the cluster: the photon pass, the maps, the cache,
/// tiles. Returns the image, the report and notes for the summary.
pub async fn render(
    cluster: &mut Cluster,
    run: &PmRun,
    progress: Arc<dyn Fn(u64) + Send + Sync>,
) -> Result<(Image, MapReport, Vec<String>), ClusterError> {
    let mut notes = Vec::new();
    let mut report = MapReport::default();

    // Pass 1: the photons, in batches.
    let start = Instant::now();
    let (batches, bg, bc) = photon_pass(cluster, run, &mut notes).await?;
    report.trace_seconds = start.elapsed().as_secs_f64();
    report.traced = batches.iter().map(|b| b.count as u64).sum();
    let g = &batches[..bg];
    let c = &batches[..bc];
    report.global_emitted = g.iter().map(|b| b.count as u64).sum();
    report.caustic_emitted = c.iter().map(|b| b.count as u64).sum();
    report.global_photons = g.iter().map(Stored::global).sum();
    report.caustic_photons = c.iter().map(|b| Stored::photons(&b.caustic)).sum();

    // The maps, to every worker once; the id names their content.
    let t = &run.template;
    let mut maps = pb::PhotonMaps {
        scene_hash: t.scene_hash.clone(),
        maps_id: Default::default(),
        global_direct: concat(g.iter().map(|b| &b.direct)),
        global_caustic: concat(g.iter().map(|b| &b.caustic)),
        global_indirect: concat(g.iter().map(|b| &b.indirect)),
        global_emitted: report.global_emitted,
        caustic: concat(c.iter().map(|b| &b.caustic)),
        caustic_emitted: report.caustic_emitted,
        indirect_map: t.pm_direct,
    };
    drop(batches);
    let mut h = blake3::Hasher::new();
    h.update(&t.scene_hash);
    for part in [
        &maps.global_direct,
        &maps.global_caustic,
        &maps.global_indirect,
        &maps.caustic,
    ] {
        h.update(&(part.len() as u64).to_le_bytes());
        h.update(part);
    }
    h.update(&maps.global_emitted.to_le_bytes());
    h.update(&maps.caustic_emitted.to_le_bytes());
    h.update(&[maps.indirect_map as u8]);
    maps.maps_id = h.finalize().as_bytes().to_vec().into();
    report.bytes_per_worker = (maps.global_direct.len()
        + maps.global_caustic.len()
        + maps.global_indirect.len()
        + maps.caustic.len()) as u64;
    let start = Instant::now();
    let (infos, _) = cluster
        .broadcast(
            "photon maps",
            |_| maps.clone(),
            false,
            Requests::Compressed,
            |mut c, m| async move {
                let r = c.load_photon_maps(m).await?.into_inner();
                Ok((r, 0, 0.0))
            },
        )
        .await?;
    report.load_seconds = start.elapsed().as_secs_f64();
    report.worker_map_bytes = infos.iter().map(|i| i.bytes).max().unwrap_or(0);
    let template = pb::TileRequest {
        maps_id: maps.maps_id.clone(),
        ..t.clone()
    };

    // The irradiance cache, level by level.
    if let Some(a) = t.irradiance_cache {
        let start = Instant::now();
        for level in 0..CACHE_LEVELS {
            let records = cache_level(cluster, &template, level, run).await?;
            report.records += (records.len() / RECORD_BYTES) as u64;
            let msg = pb::RecordLevel {
                maps_id: maps.maps_id.clone(),
                a,
                level,
                records,
            };
            cluster
                .broadcast(
                    "irradiance records",
                    |_| msg.clone(),
                    false,
                    Requests::Compressed,
                    |mut c, m| async move {
                        c.add_irradiance_records(m).await?;
                        Ok(((), 0, 0.0))
                    },
                )
                .await?;
        }
        report.cache_seconds = start.elapsed().as_secs_f64();
    }

    // Pass 2: tiles.
    let start = Instant::now();
    let img = tiles::render(
        cluster,
        template,
        run.tile_size,
        tiles::Takers::Live,
        progress,
    )
    .await?;
    report.render_seconds = start.elapsed().as_secs_f64();
    Ok((img, report, notes))
}

/// One level of the irradiance cache: its records from every tile, in
/// tile order.
async fn cache_level(
    cluster: &mut Cluster,
    template: &pb::TileRequest,
    level: u32,
    run: &PmRun,
) -> Result<bytes::Bytes, ClusterError> {
    let t = pb::TileRequest {
        cache_level: level,
        ..template.clone()
    };
    let call = move |mut client: Client, rect: Rect| {
        let req = rect.request(&t);
        async move {
            let r = client.irradiance_records(req).await?.into_inner();
            let got = Rect {
                x0: r.x0,
                y0: r.y0,
                x1: r.x1,
                y1: r.y1,
            };
            let bad = Fault::data_loss;
            if got != rect || r.level != level {
                return Err(bad(format!(
                    "answered records of {got:?} level {} for {rect:?} level {level}",
                    r.level
                )));
            }
            let n = codec::entries(&r.records, RECORD_BYTES, "irradiance records")?;
            if n > r.candidates as usize {
                return Err(bad(format!(
                    "sent {n} records for {} candidates",
                    r.candidates
                )));
            }
            Ok((r.records, r.candidates as u64, r.seconds))
        }
    };
    let rects = tiles::tiles(template.width, template.height, run.tile_size);
    let (out, _) = cluster
        .run_jobs("record tile", rects, call, Arc::new(|_| {}))
        .await?;
    Ok(concat(out.iter()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stored(n: usize) -> Stored {
        let b: bytes::Bytes = vec![0u8; n * PHOTON_BYTES].into();
        Stored {
            count: 10,
            direct: b.clone(),
            caustic: b.clone(),
            indirect: b,
        }
    }

    #[test]
    fn a_map_takes_the_smallest_prefix_that_fills_it() {
        let b = vec![stored(1), stored(2), stored(3)];
        assert_eq!(prefix(&b, 3, Stored::global), Some(1));
        assert_eq!(prefix(&b, 4, Stored::global), Some(2));
        assert_eq!(prefix(&b, 6, |s| Stored::photons(&s.caustic)), Some(3));
        assert_eq!(prefix(&b, 7, |s| Stored::photons(&s.caustic)), None);
    }

    #[test]
    fn torn_photon_answers_are_named() {
        let mut r = pb::StoredPhotons {
            first: 0,
            count: 4,
            direct: vec![0u8; PHOTON_BYTES].into(),
            ..Default::default()
        };
        assert!(check_stored(&r, 0, 4).is_ok());
        assert!(
            check_stored(&r, 8, 4)
                .unwrap_err()
                .message
                .contains("answered")
        );
        r.caustic = vec![0u8; 5].into();
        assert!(
            check_stored(&r, 0, 4)
                .unwrap_err()
                .message
                .contains("caustic")
        );
    }
}
