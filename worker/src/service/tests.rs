//! The service against a real gRPC server on 127.0.0.1:0.

use super::*;
use sppm_proto::pb::worker_client::WorkerClient;

async fn serve() -> (
    WorkerClient<tonic::transport::Channel>,
    tokio::sync::oneshot::Sender<()>,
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
    (client, tx)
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
