//! The service against a real gRPC server on 127.0.0.1:0.

use super::*;
use sppm_proto::codec;
use sppm_proto::iteration::RegionSums;
use sppm_proto::pb::worker_client::WorkerClient;

async fn serve() -> (
    WorkerClient<tonic::transport::Channel>,
    tokio::sync::oneshot::Sender<()>,
) {
    let (client, tx, _) = serve_at().await;
    (client, tx)
}

/// A server, and its address.
async fn serve_at() -> (
    WorkerClient<tonic::transport::Channel>,
    tokio::sync::oneshot::Sender<()>,
    std::net::SocketAddr,
) {
    let listener = tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap();
    let addr = listener.local_addr().unwrap();
    let (tx, rx) = tokio::sync::oneshot::channel::<()>();
    tokio::spawn(run(listener, ServeOptions::default(), async {
        let _ = rx.await;
    }));
    let client = WorkerClient::connect(format!("http://{addr}"))
        .await
        .unwrap();
    (client, tx, addr)
}

/// A server with the furnace scene loaded, and the scene's hash.
pub(super) async fn serve_with_scene() -> (
    WorkerClient<tonic::transport::Channel>,
    tokio::sync::oneshot::Sender<()>,
    [u8; 32],
) {
    let (c, stop, hash, _) = serve_with_scene_at().await;
    (c, stop, hash)
}

/// [`serve_with_scene`], and the server's address.
pub(super) async fn serve_with_scene_at() -> (
    WorkerClient<tonic::transport::Channel>,
    tokio::sync::oneshot::Sender<()>,
    [u8; 32],
    std::net::SocketAddr,
) {
    serve_with_bundle(bundle()).await
}

/// A server with the scene `b` loaded, its hash and the server's address.
pub(super) async fn serve_with_bundle(
    b: pb::SceneBundle,
) -> (
    WorkerClient<tonic::transport::Channel>,
    tokio::sync::oneshot::Sender<()>,
    [u8; 32],
    std::net::SocketAddr,
) {
    let (mut c, stop, addr) = serve_at().await;
    let hash = b.content_hash();
    c.load_scene(pb::LoadSceneRequest {
        scene_hash: hash.to_vec().into(),
        bundle: Some(b),
    })
    .await
    .unwrap();
    (c, stop, hash, addr)
}

/// The settings of an iteration of `w` x `h` regions (the rest as a
/// coordinator leaves them by default, the flux unit that of lights of
/// power 1).
pub(super) fn grid(w: u32, h: u32, seed: u64) -> pb::IterationSettings {
    pb::IterationSettings {
        width: w,
        height: h,
        seed,
        flux_exponent: -32,
        ..Default::default()
    }
}

fn bundle() -> pb::SceneBundle {
    pb::SceneBundle {
        main_name: "furnace.gltf".into(),
        main: serde_json::to_vec(&sppm_tests::gltf::furnace(0.5, 1.0))
            .unwrap()
            .into(),
        files: vec![],
    }
}

fn tile(hash: &[u8; 32]) -> pb::TileRequest {
    pb::TileRequest {
        scene_hash: hash.to_vec().into(),
        integrator: pb::TileIntegrator::Pt as i32,
        width: 8,
        height: 8,
        x0: 2,
        y0: 0,
        x1: 6,
        y1: 3,
        spp: 4,
        seed: 1,
        max_depth: 0,
        aperture_radius: None,
        focus_distance: None,
        ..Default::default()
    }
}

#[tokio::test]
async fn scenes_are_sent_once_and_named_by_hash() {
    let (mut c, _stop) = serve().await;
    let b = bundle();
    let hash = b.content_hash();
    let by_hash = |h: &[u8; 32]| pb::LoadSceneRequest {
        scene_hash: h.to_vec().into(),
        bundle: None,
    };
    // Unknown until sent; tiles of an unknown scene are refused.
    let e = c.load_scene(by_hash(&hash)).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::NotFound);
    let e = c.render_tile(tile(&hash)).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::FailedPrecondition);
    // A bundle whose hash is not the one claimed is refused.
    let wrong = pb::LoadSceneRequest {
        scene_hash: vec![7u8; 32].into(),
        bundle: Some(b.clone()),
    };
    assert_eq!(
        c.load_scene(wrong).await.unwrap_err().code(),
        tonic::Code::InvalidArgument
    );
    // Sent once, then known by hash alone.
    let full = pb::LoadSceneRequest {
        scene_hash: hash.to_vec().into(),
        bundle: Some(b),
    };
    let info = c.load_scene(full).await.unwrap().into_inner();
    assert_eq!(info.triangles, 12);
    assert_eq!(info.emissive_triangles, 12);
    assert!(c.load_scene(by_hash(&hash)).await.is_ok());

    let r = c.render_tile(tile(&hash)).await.unwrap().into_inner();
    assert_eq!((r.x0, r.y0, r.x1, r.y1), (2, 0, 6, 3));
    assert_eq!(r.rgb.len(), 4 * 3 * 3 * 4);
    assert_eq!(r.samples, 4 * 3 * 4);
    // The furnace's answer, Le / (1 - albedo) = 2, from 1024 paths a pixel:
    // the tile's mean within 4 standard errors of the 12 pixels' spread,
    // and those 4 standard errors a small share of the answer.
    let r = c
        .render_tile(pb::TileRequest {
            spp: 1024,
            ..tile(&hash)
        })
        .await
        .unwrap()
        .into_inner();
    let rgb = sppm_proto::codec::unpack_non_negative(&r.rgb, "radiance", 12 * 3).unwrap();
    let px: Vec<f64> = rgb.chunks_exact(3).map(|p| p[1] as f64).collect();
    let mean = px.iter().sum::<f64>() / 12.0;
    let se = (px.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / 11.0 / 12.0).sqrt();
    assert!(
        (mean - 2.0).abs() < 4.0 * se && 4.0 * se < 0.1,
        "mean {mean}, se {se}"
    );
    assert!(
        rgb.chunks_exact(3).all(|p| p[0] == p[1] && p[1] == p[2]),
        "grey in, grey out"
    );
    let mut bad = tile(&hash);
    bad.x1 = 9;
    let e = c.render_tile(bad).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    assert!(
        e.message().contains("outside the 8x8 image"),
        "{}",
        e.message()
    );
}

#[tokio::test]
async fn a_broken_scene_is_refused_with_its_name() {
    let (mut c, _stop) = serve().await;
    let b = pb::SceneBundle {
        main_name: "broken.gltf".into(),
        main: b"{ not json".to_vec().into(),
        files: vec![],
    };
    let req = pb::LoadSceneRequest {
        scene_hash: b.content_hash().to_vec().into(),
        bundle: Some(b),
    };
    let e = c.load_scene(req).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    assert!(
        e.message().starts_with("broken.gltf: not a valid glTF"),
        "{}",
        e.message()
    );
}

/// The photon-mapping RPCs in order, and what each refuses: photons of a
/// batch, maps whose photons are poisoned, tiles before their maps, cache
/// levels out of order.
#[tokio::test]
async fn photon_maps_are_traced_loaded_and_checked() {
    use crate::integrators::pm::cache;
    use sppm_proto::codec::PHOTON_BYTES;
    let (mut c, _stop, hash) = serve_with_scene().await;
    let batch = pb::PhotonMapBatch {
        scene_hash: hash.to_vec().into(),
        seed: 1,
        first: 0,
        count: 2000,
        max_depth: 0,
        global: true,
    };
    let stored = c
        .trace_photon_map(batch.clone())
        .await
        .unwrap()
        .into_inner();
    assert_eq!((stored.first, stored.count), (0, 2000));
    assert!(!stored.direct.is_empty() && !stored.indirect.is_empty());
    assert!(
        stored.caustic.is_empty(),
        "a furnace has no specular surface"
    );
    let e = c
        .trace_photon_map(pb::PhotonMapBatch { count: 0, ..batch })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);

    let mut pm_tile = tile(&hash);
    pm_tile.integrator = pb::TileIntegrator::Pm as i32;
    pm_tile.maps_id = vec![5u8; 32].into();
    pm_tile.pm_k = 20;
    pm_tile.pm_max_radius = 0.5;
    pm_tile.final_gather = 8;
    let e = c.render_tile(pm_tile.clone()).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::FailedPrecondition, "{}", e.message());

    let mut maps = pb::PhotonMaps {
        scene_hash: hash.to_vec().into(),
        maps_id: vec![5u8; 32].into(),
        global_direct: stored.direct.clone(),
        global_caustic: Default::default(),
        global_indirect: stored.indirect.clone(),
        global_emitted: 2000,
        caustic: Default::default(),
        caustic_emitted: 2000,
        indirect_map: false,
    };
    let mut poisoned = stored.indirect.to_vec();
    poisoned[12..16].copy_from_slice(&f32::NAN.to_le_bytes());
    let bad = pb::PhotonMaps {
        global_indirect: poisoned.into(),
        ..maps.clone()
    };
    let e = c.load_photon_maps(bad).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    assert!(
        e.message().starts_with("global_indirect: photon 0"),
        "{}",
        e.message()
    );
    let info = c.load_photon_maps(maps.clone()).await.unwrap().into_inner();
    assert_eq!(
        info.global_photons as usize,
        (stored.direct.len() + stored.indirect.len()) / PHOTON_BYTES
    );
    let r = c.render_tile(pm_tile.clone()).await.unwrap().into_inner();
    // Its values (the furnace's 2 up to the kernel bias of 2,000 photons,
    // which the pm unit tests bound) are finite and non-negative.
    sppm_proto::codec::unpack_non_negative(&r.rgb, "radiance", 12 * 3).unwrap();

    // The cache: level 1 before level 0 is refused; a tile needing the
    // whole cache before it is complete, too.
    pm_tile.irradiance_cache = Some(0.3);
    let level = |level: u32, records: bytes::Bytes| pb::RecordLevel {
        maps_id: maps.maps_id.clone(),
        a: 0.3,
        level,
        records,
    };
    let e = c
        .add_irradiance_records(level(1, Default::default()))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::FailedPrecondition);
    let e = c.render_tile(pm_tile.clone()).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::FailedPrecondition);
    for l in 0..cache::LEVELS {
        let recs = c
            .irradiance_records(pb::TileRequest {
                cache_level: l,
                ..pm_tile.clone()
            })
            .await
            .unwrap()
            .into_inner();
        c.add_irradiance_records(level(l, recs.records))
            .await
            .unwrap();
    }
    assert!(c.render_tile(pm_tile.clone()).await.is_ok());
    let e = c
        .add_irradiance_records(level(0, vec![1u8; 7].into()))
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    maps.maps_id = vec![1u8; 3].into();
    let e = c.load_photon_maps(maps).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
}

/// The SPPM photon pass over the wire: batches go to the worker's partial
/// and come back once, with their ranges, when taken; a batch that
/// overlaps one already traced is refused; a batch traced apart answers
/// with its sums and leaves the partial alone, and its sums are exactly
/// what the same batch adds to a partial.
#[tokio::test]
async fn photon_batches_add_to_one_partial_taken_once() {
    let (mut c, _stop, hash) = serve_with_scene().await;
    let (w, h) = (8u32, 8u32);
    let iteration = pb::IterationRequest {
        scene_hash: hash.to_vec().into(),
        settings: Some(grid(w, h, 2)),
        iteration: 1,
        camera_iteration: 1,
        radii: codec::pack_f32_zstd(&[0.2; 64]),
        ld_rows: h,
        ..Default::default()
    };
    let e = c
        .begin_iteration(pb::IterationRequest {
            settings: Some(pb::IterationSettings {
                flux_exponent: 301,
                ..iteration.settings.unwrap()
            }),
            ..iteration.clone()
        })
        .await
        .unwrap_err();
    assert!(e.message().contains("flux exponent 301"), "{}", e.message());
    c.begin_iteration(iteration).await.unwrap();
    let batch = |first, count, reply_sums| pb::PhotonBatch {
        scene_hash: hash.to_vec().into(),
        iteration: 1,
        first,
        count,
        reply_sums,
    };
    let take = pb::PartialRequest {
        scene_hash: hash.to_vec().into(),
        iteration: 1,
        ..Default::default()
    };
    c.trace_photons(batch(500, 500, false)).await.unwrap();
    c.trace_photons(batch(0, 500, false)).await.unwrap();
    let e = c.trace_photons(batch(900, 200, false)).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::FailedPrecondition, "{}", e.message());
    let apart = c
        .trace_photons(batch(0, 1000, true))
        .await
        .unwrap()
        .into_inner()
        .sums
        .unwrap();
    let partial = c.take_partial(take.clone()).await.unwrap().into_inner();
    let ranges: Vec<(u64, u32)> = partial.ranges.iter().map(|r| (r.first, r.count)).collect();
    assert_eq!(ranges, [(0, 500), (500, 500)]);
    assert_eq!(apart.ranges.len(), 1);
    let (got, want) = (
        RegionSums::decode(&partial, 64).unwrap(),
        RegionSums::decode(&apart, 64).unwrap(),
    );
    assert!(!got.regions.is_empty());
    assert_eq!(got, want, "two batches of 500 are the batch of 1000");
    // The round's stripes come from that same take, and together are it.
    let mut halves = RegionSums::default();
    for stripe in 0..2 {
        let half = pb::PartialRequest {
            stripe,
            stripes: 2,
            ..take.clone()
        };
        let p = c.take_partial(half).await.unwrap().into_inner();
        assert_eq!(p.ranges, partial.ranges);
        let bounds = codec::stripe_bounds(64, stripe, 2).unwrap();
        let arrays = RegionSums::decode_stripe(&p, 64, bounds).unwrap();
        assert!(!arrays.regions.is_empty());
        halves = halves.add(&arrays).unwrap();
    }
    assert_eq!(halves, got);
    let e = c
        .take_partial(pb::PartialRequest {
            stripe: 2,
            stripes: 2,
            ..take.clone()
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument, "{}", e.message());
    // The next round's take is empty; the round before is over.
    let next = pb::PartialRequest {
        round: 1,
        ..take.clone()
    };
    let again = c.take_partial(next).await.unwrap().into_inner();
    assert!(again.ranges.is_empty() && again.regions.is_empty());
    let e = c.take_partial(take).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::FailedPrecondition, "{}", e.message());
    // Another iteration's batches are refused.
    let e = c
        .trace_photons(pb::PhotonBatch {
            iteration: 2,
            ..batch(0, 10, false)
        })
        .await
        .unwrap_err();
    assert_eq!(e.code(), tonic::Code::FailedPrecondition);
}

/// The camera pass a `BeginIteration` asks to be traced ahead
/// (`ahead_camera_iteration`) starts when the worker has no batch left or
/// at the iteration's first take, and is the one the next `BeginIteration`
/// would trace: the same direct light and visible points. One of another
/// request (other rows) is not used, and none is traced before a batch
/// or a take.
#[tokio::test]
async fn a_camera_pass_traced_ahead_is_the_same_pass() {
    let (mut c, _stop, hash) = serve_with_scene().await;
    let begin = |iteration: u64, ahead: Option<u64>| pb::IterationRequest {
        scene_hash: hash.to_vec().into(),
        settings: Some(grid(8, 8, 4)),
        iteration,
        camera_iteration: iteration,
        radii: codec::pack_f32_zstd(&[0.2; 64]),
        ld_first_row: 2,
        ld_rows: 3,
        ahead_camera_iteration: ahead,
        ..Default::default()
    };
    let take = |iteration: u64| pb::PartialRequest {
        scene_hash: hash.to_vec().into(),
        iteration,
        ..Default::default()
    };
    let batch = pb::PhotonBatch {
        scene_hash: hash.to_vec().into(),
        iteration: 3,
        first: 0,
        count: 100,
        reply_sums: false,
    };
    let fresh = c
        .begin_iteration(begin(4, None))
        .await
        .unwrap()
        .into_inner();
    assert!(!fresh.ahead && !fresh.ld.is_empty());
    // A camera iteration past the next iteration is refused.
    let e = c.begin_iteration(begin(3, Some(5))).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument, "{}", e.message());
    // And so is any pass ahead of the last iteration there can be.
    let e = c
        .begin_iteration(begin(u64::MAX, Some(0)))
        .await
        .unwrap_err();
    assert!(e.message().contains("or there is none"), "{}", e.message());
    // No take, no pass ahead.
    c.begin_iteration(begin(3, Some(4))).await.unwrap();
    let used = c
        .begin_iteration(begin(4, None))
        .await
        .unwrap()
        .into_inner();
    assert!(!used.ahead);
    // Ahead from the first take on, with no batch.
    c.begin_iteration(begin(3, Some(4))).await.unwrap();
    c.take_partial(take(3)).await.unwrap();
    let used = c
        .begin_iteration(begin(4, None))
        .await
        .unwrap()
        .into_inner();
    assert!(used.ahead);
    assert_eq!(used.ld, fresh.ld);
    // Ahead once the last batch is traced, with no take.
    c.begin_iteration(begin(3, Some(4))).await.unwrap();
    c.trace_photons(batch.clone()).await.unwrap();
    let used = c
        .begin_iteration(begin(4, None))
        .await
        .unwrap()
        .into_inner();
    assert!(used.ahead);
    assert_eq!(
        (used.ld, used.visible_points),
        (fresh.ld.clone(), fresh.visible_points)
    );
    // Ahead for other rows: not used, and the pass is traced again.
    c.begin_iteration(begin(3, Some(4))).await.unwrap();
    c.take_partial(take(3)).await.unwrap();
    let other = pb::IterationRequest {
        ld_first_row: 0,
        ..begin(4, None)
    };
    let again = c.begin_iteration(other.clone()).await.unwrap().into_inner();
    assert!(!again.ahead);
    let (mut d, _stop_d, _) = serve_with_scene().await;
    let other_fresh = d.begin_iteration(other).await.unwrap().into_inner();
    assert_eq!(again.ld, other_fresh.ld);
}

/// Replay workers (the load generator) answer with the partial a real
/// worker makes of the same photons, under the ranges each was given, with
/// each its rows of the real direct light; they serve nothing but SPPM.
#[tokio::test]
async fn replay_workers_replay_a_real_partial_under_their_own_ranges() {
    let (mut real, _stop, hash) = serve_with_scene().await;
    let mut listeners = Vec::new();
    for _ in 0..2 {
        listeners.push(tokio::net::TcpListener::bind("127.0.0.1:0").await.unwrap());
    }
    let addrs: Vec<_> = listeners.iter().map(|l| l.local_addr().unwrap()).collect();
    let (_tx, rx) = tokio::sync::oneshot::channel::<()>();
    tokio::spawn(run_replay(listeners, None, 300, async {
        let _ = rx.await;
    }));
    let mut replay = Vec::new();
    for a in &addrs {
        let mut c = WorkerClient::connect(format!("http://{a}")).await.unwrap();
        c.load_scene(pb::LoadSceneRequest {
            scene_hash: hash.to_vec().into(),
            bundle: Some(bundle()),
        })
        .await
        .unwrap();
        replay.push(c);
    }
    let begin = |first: u32, rows: u32| pb::IterationRequest {
        scene_hash: hash.to_vec().into(),
        settings: Some(grid(8, 8, 5)),
        radii: codec::pack_f32_zstd(&[0.2; 64]),
        ld_first_row: first,
        ld_rows: rows,
        ..Default::default()
    };
    let batch = |first: u64, count: u32| pb::PhotonBatch {
        scene_hash: hash.to_vec().into(),
        iteration: 0,
        first,
        count,
        reply_sums: false,
    };
    let take = pb::PartialRequest {
        scene_hash: hash.to_vec().into(),
        iteration: 0,
        ..Default::default()
    };
    let ld = real
        .begin_iteration(begin(0, 8))
        .await
        .unwrap()
        .into_inner()
        .ld;
    real.trace_photons(batch(0, 300)).await.unwrap();
    let want = real.take_partial(take.clone()).await.unwrap().into_inner();
    let want = RegionSums::decode(&want, 64).unwrap();
    // Each replay worker: its rows of the real direct light (12 bytes a pixel).
    for (k, c) in replay.iter_mut().enumerate() {
        let got = c.begin_iteration(begin(4 * k as u32, 4)).await.unwrap();
        assert_eq!(got.into_inner().ld, ld.slice(k * 384..(k + 1) * 384));
    }
    let (a, b) = replay.split_at_mut(1);
    a[0].trace_photons(batch(200, 50)).await.unwrap();
    a[0].trace_photons(batch(0, 100)).await.unwrap();
    b[0].trace_photons(batch(100, 100)).await.unwrap();
    let ranges = |p: &pb::PhotonPartial| -> Vec<(u64, u32)> {
        p.ranges.iter().map(|r| (r.first, r.count)).collect()
    };
    let pa = a[0].take_partial(take.clone()).await.unwrap().into_inner();
    let pb_ = b[0].take_partial(take.clone()).await.unwrap().into_inner();
    assert_eq!(ranges(&pa), vec![(0, 100), (200, 50)]);
    assert_eq!(ranges(&pb_), vec![(100, 100)]);
    for p in [&pa, &pb_] {
        assert_eq!(RegionSums::decode(p, 64).unwrap(), want);
    }
    // A stripe of the same round: the recorded sums' stripe, the same
    // ranges.
    let bounds = codec::stripe_bounds(64, 1, 3).unwrap();
    let third = pb::PartialRequest {
        stripe: 1,
        stripes: 3,
        ..take.clone()
    };
    let p = a[0].take_partial(third).await.unwrap().into_inner();
    assert_eq!(ranges(&p), ranges(&pa));
    let got = RegionSums::decode_stripe(&p, 64, bounds).unwrap();
    assert_eq!(got, want.stripe(bounds));
    // Taken: the next round's take covers nothing and sums nothing.
    let next = pb::PartialRequest { round: 1, ..take };
    let again = a[0].take_partial(next).await.unwrap().into_inner();
    assert!(again.ranges.is_empty() && again.regions.is_empty() && again.phi.is_empty());
    let e = a[0].render_tile(tile(&hash)).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::Unimplemented);
}
