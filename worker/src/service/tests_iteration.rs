//! `BeginIteration` against real gRPC servers on 127.0.0.1:0: its first
//! batch (the same partial as the same photons sent as `TracePhotons`,
//! entered before the answer, checked like one), and a relay beginning
//! its children.

use super::tests::{grid, serve_with_scene, serve_with_scene_at};
use sppm_proto::codec;
use sppm_proto::iteration::RegionSums;
use sppm_proto::pb;

/// A first batch of photons [0, 300), then a `TracePhotons` of
/// [300, 500), give the partial of the two batches sent as calls, bit for
/// bit and under the same ranges; a batch overlapping the first is
/// refused (it is entered before the answer); a first batch of no photons
/// or past the last photon index is refused by name.
#[tokio::test]
async fn a_first_batch_is_the_batch_a_call_would_trace() {
    let (mut c, _stop, hash) = serve_with_scene().await;
    let (mut d, _stop_d, _) = serve_with_scene().await;
    let begin = |first_batch: Option<(u64, u32)>| pb::IterationRequest {
        scene_hash: hash.to_vec().into(),
        settings: Some(grid(8, 8, 7)),
        iteration: 2,
        camera_iteration: 2,
        radii: codec::pack_f32_zstd(&[0.2; 64]),
        ld_rows: 8,
        first_batch: first_batch.map(|(first, count)| pb::PhotonRange { first, count }),
        ..Default::default()
    };
    let batch = |first, count| pb::PhotonBatch {
        scene_hash: hash.to_vec().into(),
        iteration: 2,
        first,
        count,
        reply_sums: false,
    };
    let take = pb::PartialRequest {
        scene_hash: hash.to_vec().into(),
        iteration: 2,
        ..Default::default()
    };
    for (bad, says) in [
        ((0, 0), "photon count 0"),
        ((u64::MAX - 5, 10), "run past the last photon index"),
    ] {
        let e = c.begin_iteration(begin(Some(bad))).await.unwrap_err();
        assert_eq!(e.code(), tonic::Code::InvalidArgument, "{}", e.message());
        assert!(e.message().contains(says), "{}", e.message());
    }
    // With the first batch.
    let with = c
        .begin_iteration(begin(Some((0, 300))))
        .await
        .unwrap()
        .into_inner();
    let e = c.trace_photons(batch(200, 200)).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::FailedPrecondition, "{}", e.message());
    assert!(e.message().contains("overlap [0, 300)"), "{}", e.message());
    c.trace_photons(batch(300, 200)).await.unwrap();
    let got = c.take_partial(take.clone()).await.unwrap().into_inner();
    // The same photons as two calls.
    let without = d.begin_iteration(begin(None)).await.unwrap().into_inner();
    d.trace_photons(batch(0, 300)).await.unwrap();
    d.trace_photons(batch(300, 200)).await.unwrap();
    let want = d.take_partial(take).await.unwrap().into_inner();
    assert_eq!(with.ld, without.ld);
    let ranges: Vec<(u64, u32)> = got.ranges.iter().map(|r| (r.first, r.count)).collect();
    assert_eq!(ranges, [(0, 300), (300, 200)]);
    assert_eq!(got.ranges, want.ranges);
    let (got, want) = (
        RegionSums::decode(&got, 64).unwrap(),
        RegionSums::decode(&want, 64).unwrap(),
    );
    assert!(!got.regions.is_empty());
    assert_eq!(got, want);
}

/// A relay begins its child with the child's rows and first batch (the
/// same direct light as the child's rows begun directly; the first batch
/// in the child's partial), answers for it in `below`, and names a child
/// it cannot reach in `left_out`.
#[tokio::test]
async fn a_relay_begins_its_children_and_answers_for_them() {
    let (mut relay, _stop_r, hash) = serve_with_scene().await;
    let (mut child, _stop_c, _, child_addr) = serve_with_scene_at().await;
    let (mut solo, _stop_s, _) = serve_with_scene().await;
    let begin = |first: u32, rows: u32| pb::IterationRequest {
        scene_hash: hash.to_vec().into(),
        settings: Some(grid(8, 8, 9)),
        iteration: 1,
        camera_iteration: 1,
        radii: codec::pack_f32_zstd(&[0.2; 64]),
        ld_first_row: first,
        ld_rows: rows,
        ..Default::default()
    };
    // Nothing listens on port 1 of loopback.
    let gone = "127.0.0.1:1".to_string();
    let kid = |address: String, first: u32| pb::BeginChild {
        address,
        ld_first_row: first,
        ld_rows: 3,
        first_batch: Some(pb::PhotonRange {
            first: 0,
            count: 100,
        }),
        children: Vec::new(),
    };
    let req = pb::IterationRequest {
        children: vec![kid(child_addr.to_string(), 2), kid(gone.clone(), 5)],
        deadline_ms: 20_000,
        ..begin(0, 2)
    };
    let r = relay.begin_iteration(req).await.unwrap().into_inner();
    assert_eq!(r.left_out, [gone]);
    assert_eq!(r.below.len(), 1);
    let b = &r.below[0];
    assert_eq!(
        (b.address.as_str(), b.ld_first_row, b.ld_rows),
        (child_addr.to_string().as_str(), 2, 3)
    );
    let own = solo
        .begin_iteration(begin(0, 2))
        .await
        .unwrap()
        .into_inner();
    let direct = solo
        .begin_iteration(begin(2, 3))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(r.ld, own.ld);
    assert_eq!(b.ld, direct.ld);
    let take = pb::PartialRequest {
        scene_hash: hash.to_vec().into(),
        iteration: 1,
        ..Default::default()
    };
    let p = child.take_partial(take).await.unwrap().into_inner();
    let ranges: Vec<(u64, u32)> = p.ranges.iter().map(|r| (r.first, r.count)).collect();
    assert_eq!(ranges, [(0, 100)]);
}

/// A `BeginIteration` of an older iteration of the render a worker is in
/// (one that stalled on the way and woke late) is refused, and the
/// render's iteration stays current; an older iteration of another
/// render, or of a render not named, begins as before.
#[tokio::test]
async fn a_late_begin_of_an_older_iteration_is_refused() {
    let (mut c, _stop, hash) = serve_with_scene().await;
    let begin = |render: u64, iteration: u64| pb::IterationRequest {
        scene_hash: hash.to_vec().into(),
        settings: Some(grid(8, 8, 7)),
        iteration,
        camera_iteration: iteration,
        radii: codec::pack_f32_zstd(&[0.2; 64]),
        ld_rows: 8,
        render,
        ..Default::default()
    };
    let batch = |iteration| pb::PhotonBatch {
        scene_hash: hash.to_vec().into(),
        iteration,
        first: 0,
        count: 50,
        reply_sums: false,
    };
    c.begin_iteration(begin(41, 5)).await.unwrap();
    let e = c.begin_iteration(begin(41, 4)).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::FailedPrecondition, "{}", e.message());
    assert!(
        e.message()
            .contains("iteration 4 of this render came after its iteration 5"),
        "{}",
        e.message()
    );
    // Iteration 5 is still the one photons go to.
    c.trace_photons(batch(5)).await.unwrap();
    // The same iteration again (a pass begun again) is no older.
    c.begin_iteration(begin(41, 5)).await.unwrap();
    // Another render, or none named, may start where it likes.
    c.begin_iteration(begin(42, 0)).await.unwrap();
    c.trace_photons(batch(0)).await.unwrap();
    c.begin_iteration(begin(42, 3)).await.unwrap();
    c.begin_iteration(begin(0, 1)).await.unwrap();
    c.trace_photons(batch(1)).await.unwrap();
}

/// Radii from footprints over gRPC: the regions sent as 0 take their
/// footprint's radius, the reply returns the direct-light rows' radii as
/// traced (and nothing once no region of those rows is 0), and the photons
/// deposit with them: the same partial as a request naming those radii.
/// A rule that is not finite and positive is refused by name.
#[tokio::test]
async fn radii_from_footprints_are_the_radii_traced_and_returned() {
    let (mut c, _stop, hash) = serve_with_scene().await;
    let mut radii = vec![0.2f32; 64];
    radii[..24].fill(0.0);
    let begin = |radii: &[f32], rows: (u32, u32), rule: Option<(f32, f32)>| pb::IterationRequest {
        scene_hash: hash.to_vec().into(),
        settings: Some(pb::IterationSettings {
            footprint_radius: rule.map(|(scale, max)| pb::FootprintRadius { scale, max }),
            ..grid(8, 8, 7)
        }),
        iteration: 1,
        camera_iteration: 1,
        radii: codec::pack_f32_zstd(radii),
        ld_first_row: rows.0,
        ld_rows: rows.1,
        first_batch: Some(pb::PhotonRange {
            first: 0,
            count: 2000,
        }),
        ..Default::default()
    };
    let take = pb::PartialRequest {
        scene_hash: hash.to_vec().into(),
        iteration: 1,
        ..Default::default()
    };
    for bad in [(0.0, 0.5), (1.0, f32::NAN), (f32::INFINITY, 0.5)] {
        let e = c
            .begin_iteration(begin(&radii, (0, 8), Some(bad)))
            .await
            .unwrap_err();
        assert_eq!(e.code(), tonic::Code::InvalidArgument);
        assert!(
            e.message().contains("footprint radius scale"),
            "{}",
            e.message()
        );
    }
    let r = c
        .begin_iteration(begin(&radii, (0, 8), Some((1.0, 0.5))))
        .await
        .unwrap()
        .into_inner();
    let traced = codec::unpack_non_negative(&r.radii, "radii", 64).unwrap();
    assert!(
        traced[..24].iter().all(|&v| v > 0.0 && v <= 0.5),
        "{traced:?}"
    );
    assert!(
        traced[..24].iter().any(|&v| v < 0.5),
        "every footprint at the largest"
    );
    assert_eq!(traced[24..], radii[24..]);
    let by_footprint = c.take_partial(take.clone()).await.unwrap().into_inner();
    // No region of rows 4 to 7 is 0: they return nothing.
    let r = c
        .begin_iteration(begin(&radii, (4, 4), Some((1.0, 0.5))))
        .await
        .unwrap()
        .into_inner();
    assert!(r.radii.is_empty());
    let r = c
        .begin_iteration(begin(&radii, (2, 2), Some((1.0, 0.5))))
        .await
        .unwrap()
        .into_inner();
    assert_eq!(
        codec::unpack_non_negative(&r.radii, "radii", 16).unwrap(),
        traced[16..32]
    );
    // The radii named: the same partial, to the bit.
    c.begin_iteration(begin(&traced, (0, 8), None))
        .await
        .unwrap();
    let named = c.take_partial(take).await.unwrap().into_inner();
    let by_footprint = RegionSums::decode(&by_footprint, 64).unwrap();
    assert!(
        by_footprint.regions.iter().any(|&j| j < 24),
        "no photon in a footprint's disk"
    );
    assert_eq!(by_footprint, RegionSums::decode(&named, 64).unwrap());
}

/// The camera sampler over gRPC: SOBOL's direct light is other numbers
/// than INDEPENDENT's, the same on a second server (a pure function of the
/// request), and an unknown sampler is refused by name.
#[tokio::test]
async fn the_camera_sampler_is_the_request_s() {
    let (mut c, _stop, hash) = serve_with_scene().await;
    let (mut d, _stop_d, _) = serve_with_scene().await;
    let begin = |iteration: u64, camera_sampler: i32| pb::IterationRequest {
        scene_hash: hash.to_vec().into(),
        settings: Some(pb::IterationSettings {
            camera_sampler,
            ..grid(8, 8, 7)
        }),
        iteration,
        camera_iteration: iteration,
        radii: codec::pack_f32_zstd(&[0.2; 64]),
        ld_rows: 8,
        ..Default::default()
    };
    let (sobol, independent) = (
        pb::PhotonSampler::Sobol as i32,
        pb::PhotonSampler::Independent as i32,
    );
    let s = c
        .begin_iteration(begin(1, sobol))
        .await
        .unwrap()
        .into_inner();
    let again = d
        .begin_iteration(begin(1, sobol))
        .await
        .unwrap()
        .into_inner();
    let i = c
        .begin_iteration(begin(2, independent))
        .await
        .unwrap()
        .into_inner();
    let j = d
        .begin_iteration(begin(2, sobol))
        .await
        .unwrap()
        .into_inner();
    assert!(!s.ld.is_empty());
    assert_eq!(s.ld, again.ld);
    assert_ne!(i.ld, j.ld);
    let e = c.begin_iteration(begin(3, 7)).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    assert!(e.message().contains("camera sampler 7"), "{}", e.message());
}

/// A server with cornell-box loaded (its light is seen in a mirror sphere
/// and through a glass one), and the scene's hash.
async fn serve_cornell() -> (Client, tokio::sync::oneshot::Sender<()>, [u8; 32]) {
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenes/cornell-box/scene.gltf");
    let b = pb::SceneBundle::from_path(&path).unwrap();
    let (c, stop, hash, _) = super::tests::serve_with_bundle(b).await;
    (c, stop, hash)
}

type Client = pb::worker_client::WorkerClient<tonic::transport::Channel>;

async fn ld_of(c: &mut Client, r: pb::IterationRequest) -> Vec<u8> {
    c.begin_iteration(r).await.unwrap().into_inner().ld.to_vec()
}

/// `specular_paths` over gRPC, on cornell-box: 8 paths give other
/// direct light than 1, the same on a second server; 0 (unset) is 1; more
/// than 256 is refused by name.
#[tokio::test]
async fn the_specular_paths_are_the_request_s() {
    let (mut c, _stop, hash) = serve_cornell().await;
    let (mut d, _stop_d, _) = serve_cornell().await;
    let begin = |iteration: u64, specular_paths: u32| pb::IterationRequest {
        scene_hash: hash.to_vec().into(),
        settings: Some(pb::IterationSettings {
            specular_paths,
            ..grid(32, 32, 7)
        }),
        iteration,
        camera_iteration: iteration,
        radii: codec::pack_f32_zstd(&[0.05; 1024]),
        ld_rows: 32,
        ..Default::default()
    };
    let eight = ld_of(&mut c, begin(1, 8)).await;
    assert!(!eight.is_empty());
    assert_eq!(eight, ld_of(&mut d, begin(1, 8)).await);
    assert_ne!(eight, ld_of(&mut d, begin(1, 1)).await);
    assert_eq!(
        ld_of(&mut c, begin(2, 0)).await,
        ld_of(&mut d, begin(2, 1)).await
    );
    let e = c.begin_iteration(begin(3, 257)).await.unwrap_err();
    assert_eq!(e.code(), tonic::Code::InvalidArgument);
    assert!(
        e.message().contains("specular paths 257"),
        "{}",
        e.message()
    );
}

/// Images whose sides are each within bounds but whose pixels are not are
/// refused by name before anything is allocated, by the path tracer's
/// tiles and by SPPM's iterations alike: a tile of 65536 x 32768 pixels
/// allocated 25.7 GB, and 65536 x 65536 (2^32, a u32 pixel count of 0)
/// answered OK with an empty image.
#[tokio::test]
async fn an_image_past_the_pixel_budget_is_refused_by_name() {
    let (mut c, _stop, hash) = serve_with_scene().await;
    for (w, h) in [(65536u32, 32768u32), (65536, 65536)] {
        let tile = pb::TileRequest {
            scene_hash: hash.to_vec().into(),
            integrator: pb::TileIntegrator::Pt as i32,
            width: w,
            height: h,
            x1: w,
            y1: h,
            spp: 1,
            ..Default::default()
        };
        let e = c.render_tile(tile).await.unwrap_err();
        assert_eq!(e.code(), tonic::Code::InvalidArgument, "{}", e.message());
        assert!(
            e.message().contains(&format!("image size {w}x{h}")),
            "{}",
            e.message()
        );
        let begin = pb::IterationRequest {
            scene_hash: hash.to_vec().into(),
            settings: Some(pb::IterationSettings {
                width: w,
                height: h,
                flux_exponent: -32,
                ..Default::default()
            }),
            radii: codec::pack_f32_zstd(&[0.2; 64]),
            ld_rows: 1,
            ..Default::default()
        };
        let e = c.begin_iteration(begin).await.unwrap_err();
        assert_eq!(e.code(), tonic::Code::InvalidArgument, "{}", e.message());
        assert!(
            e.message().contains(&format!("image size {w}x{h}")),
            "{}",
            e.message()
        );
    }
}
