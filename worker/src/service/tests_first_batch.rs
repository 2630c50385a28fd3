//! `BeginIteration`'s first batch, against a real gRPC server on
//! 127.0.0.1:0: the same partial as the same photons sent as
//! `TracePhotons`, entered before the answer, and checked like one.

use super::tests::serve_with_scene;
use sppm_proto::codec;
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
        width: 8,
        height: 8,
        seed: 7,
        iteration: 2,
        camera_iteration: 2,
        radii: codec::pack_f32_zstd(&[0.2; 64]),
        ld_rows: 8,
        flux_exponent: -32,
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
        codec::PartialArrays::decode(&got, 64).unwrap(),
        codec::PartialArrays::decode(&want, 64).unwrap(),
    );
    assert!(!got.regions.is_empty());
    assert_eq!(got, want);
}
