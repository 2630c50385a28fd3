//! The standard gRPC health service (`grpc.health.v1`, what Kubernetes'
//! gRPC probes call) on a real worker and a real listening coordinator:
//! answered without the render's token, with states that mean something.

use sppm_tests::fault::{self, signal};
use sppm_tests::procs::{self, Worker};
use tonic_health::pb::HealthCheckRequest;
use tonic_health::pb::health_check_response::ServingStatus;
use tonic_health::pb::health_client::HealthClient;

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()
        .unwrap()
}

async fn client(addr: &str) -> HealthClient<tonic::transport::Channel> {
    let channel = tonic::transport::Endpoint::from_shared(format!("http://{addr}"))
        .unwrap()
        .connect()
        .await
        .unwrap();
    HealthClient::new(channel)
}

async fn check(
    c: &mut HealthClient<tonic::transport::Channel>,
    service: &str,
) -> Result<ServingStatus, tonic::Code> {
    c.check(HealthCheckRequest {
        service: service.into(),
    })
    .await
    .map(|r| r.into_inner().status())
    .map_err(|s| s.code())
}

/// A worker with a token: the probe needs none, while the worker's own
/// service still refuses a caller without it. SERVING, for the server and
/// for `sppm.v1.Worker`, from the moment it prints its address; a Watch
/// open when SIGTERM comes gets NOT_SERVING, then ends, and the worker
/// exits cleanly (the open stream does not hold its shutdown).
#[test]
fn a_worker_is_serving_until_sigterm_and_needs_no_token_for_it() {
    let mut w = Worker::start(&["--token", "secret"]);
    runtime().block_on(async {
        let mut c = client(&w.addr).await;
        assert_eq!(check(&mut c, "").await, Ok(ServingStatus::Serving));
        assert_eq!(
            check(&mut c, "sppm.v1.Worker").await,
            Ok(ServingStatus::Serving)
        );
        assert_eq!(
            check(&mut c, "sppm.v1.Nothing").await,
            Err(tonic::Code::NotFound)
        );
        let mut worker =
            sppm_proto::pb::worker_client::WorkerClient::connect(format!("http://{}", w.addr))
                .await
                .unwrap();
        let hello = worker.hello(sppm_proto::pb::HelloRequest::default()).await;
        assert_eq!(
            hello.map(|_| ()).map_err(|s| s.code()),
            Err(tonic::Code::Unauthenticated)
        );

        let mut watch = c
            .watch(HealthCheckRequest {
                service: "sppm.v1.Worker".into(),
            })
            .await
            .unwrap()
            .into_inner();
        let first = watch.message().await.unwrap().unwrap();
        assert_eq!(first.status(), ServingStatus::Serving);
        signal(w.child.id(), "-TERM");
        let next = tokio::time::timeout(std::time::Duration::from_secs(10), watch.message())
            .await
            .expect("no word from the watch after SIGTERM")
            .unwrap()
            .expect("the watch ended without NOT_SERVING");
        assert_eq!(next.status(), ServingStatus::NotServing);
        let end = tokio::time::timeout(std::time::Duration::from_secs(10), watch.message()).await;
        assert!(
            matches!(end, Ok(Ok(None)) | Ok(Err(_))),
            "the watch went on: {end:?}"
        );
    });
    let t0 = std::time::Instant::now();
    let status = loop {
        if let Some(s) = w.child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed().as_secs() < 20,
            "the worker did not exit after SIGTERM"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    };
    assert!(status.success(), "the worker exited with {status}");
}

/// A listening coordinator is SERVING for `sppm.v1.Coordinator` while it
/// waits for its first worker (it takes joins), and without the token; the
/// render then completes with the worker that joined.
#[test]
fn a_listening_coordinator_is_serving_while_it_takes_joins() {
    let dir = procs::scratch("health-coordinator");
    let mut coord = fault::start(
        &dir.join("joined.exr"),
        &["--listen", "127.0.0.1:0", "--token", "secret"],
    );
    let (addr, _stderr) = fault::listening_addr(&mut coord);
    runtime().block_on(async {
        let mut c = client(&addr).await;
        assert_eq!(
            check(&mut c, "sppm.v1.Coordinator").await,
            Ok(ServingStatus::Serving)
        );
        assert_eq!(check(&mut c, "").await, Ok(ServingStatus::Serving));
    });
    let _w = Worker::start(&["--token", "secret", "--join", &addr]);
    let (o, _) = fault::finish(coord);
    assert!(o.status.success());
}

/// A worker told to join a coordinator that never comes up keeps trying
/// for --join-wait, then gives up with an error that names it.
#[test]
fn a_worker_gives_up_on_an_unreachable_coordinator_after_join_wait() {
    let free = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = free.local_addr().unwrap().to_string();
    drop(free);
    let t0 = std::time::Instant::now();
    let o = procs::sppm_worker()
        .args(["--listen", "127.0.0.1:0", "--token", "t", "--join", &addr])
        .args(["--join-wait", "2", "--exit-when-done"])
        .output()
        .unwrap();
    let took = t0.elapsed().as_secs_f64();
    assert_eq!(o.status.code(), Some(1), "{}", procs::stderr(&o));
    assert!(
        procs::stderr(&o).contains(&format!("cannot reach the coordinator at {addr}")),
        "{}",
        procs::stderr(&o)
    );
    assert!(
        (1.0..15.0).contains(&took),
        "gave up after {took:.1} s, not about 2"
    );
}
