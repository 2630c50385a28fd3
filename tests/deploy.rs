//! The Kubernetes manifests of `deploy/` cannot drift from the binaries:
//! the commands and arguments of the rendered `small` overlay
//! (`kubectl kustomize`) are run as local processes on loopback, the
//! workers started before the coordinator as a cluster may start them, and
//! the image is the same bytes as `sppm render --workers 2` of the same
//! render flags. The addresses the manifests wire together (the Service the
//! workers join, the ports the probes and Prometheus use) are checked to
//! agree with each other first.

use serde::Deserialize;
use serde_json::Value;
use sppm_tests::procs::{self, Killed};
use std::process::{Child, Command};

/// The objects of `deploy/overlays/NAME`, as kustomize renders them.
fn rendered(overlay: &str) -> Vec<Value> {
    let dir = procs::repo().join("deploy/overlays").join(overlay);
    let o = Command::new("kubectl")
        .arg("kustomize")
        .arg(&dir)
        .output()
        .expect("run kubectl (kubectl kustomize renders the manifests)");
    assert!(
        o.status.success(),
        "kubectl kustomize {}: {}",
        dir.display(),
        procs::stderr(&o)
    );
    let text = String::from_utf8(o.stdout).unwrap();
    serde_yaml_ng::Deserializer::from_str(&text)
        .map(|doc| Value::deserialize(doc).expect("kustomize wrote YAML"))
        .collect()
}

fn object<'a>(objects: &'a [Value], kind: &str, name: &str) -> &'a Value {
    objects
        .iter()
        .find(|o| o["kind"] == kind && o["metadata"]["name"] == name)
        .unwrap_or_else(|| panic!("no {kind} {name} in the manifests"))
}

/// A Job's one container.
fn container(job: &Value) -> &Value {
    let c = &job["spec"]["template"]["spec"]["containers"];
    assert_eq!(c.as_array().map(Vec::len), Some(1), "one container a pod");
    &c[0]
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_str().expect("arguments are strings").to_string())
        .collect()
}

/// The value after `flag` in `args`.
fn after<'a>(args: &'a [String], flag: &str) -> &'a str {
    let i = args
        .iter()
        .position(|a| a == flag)
        .unwrap_or_else(|| panic!("no {flag} in {args:?}"));
    &args[i + 1]
}

fn port_of(addr: &str) -> u16 {
    addr.rsplit_once(':').unwrap().1.parse().unwrap()
}

/// The container port named `name`.
fn container_port(c: &Value, name: &str) -> u16 {
    c["ports"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == name)
        .and_then(|p| p["containerPort"].as_u64())
        .unwrap_or_else(|| panic!("no port {name}")) as u16
}

/// `args` with `flag VALUE` left out.
fn without(args: &[String], flag: &str) -> Vec<String> {
    match args.iter().position(|a| a == flag) {
        Some(i) => [&args[..i], &args[i + 2..]].concat(),
        None => args.to_vec(),
    }
}

/// `args` with `flag`'s value replaced.
fn with(args: &[String], flag: &str, value: &str) -> Vec<String> {
    let mut a = args.to_vec();
    let i = a.iter().position(|x| x == flag).unwrap();
    a[i + 1] = value.to_string();
    a
}

/// Waits for `child` to exit, at most `secs` seconds.
fn exits(child: &mut Child, secs: u64, what: &str) -> std::process::ExitStatus {
    let t0 = std::time::Instant::now();
    loop {
        if let Some(s) = child.try_wait().unwrap() {
            return s;
        }
        assert!(
            t0.elapsed().as_secs() < secs,
            "{what} did not exit within {secs} s"
        );
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
}

#[test]
fn the_small_overlay_run_as_local_processes_renders_the_bytes_of_two_local_workers() {
    let objects = rendered("small");
    let coordinator = container(object(&objects, "Job", "sppm-coordinator"));
    let workers_job = object(&objects, "Job", "sppm-workers");
    let worker = container(workers_job);
    let service = object(&objects, "Service", "sppm-coordinator");
    let (c_args, w_args) = (strings(&coordinator["args"]), strings(&worker["args"]));
    assert_eq!(strings(&coordinator["command"]), ["sppm"]);
    assert_eq!(strings(&worker["command"]), ["sppm-worker"]);

    // The wiring: workers join the Service, which leads to the port the
    // coordinator listens on; they advertise the port they listen on;
    // Prometheus is pointed at the metrics port; both read the token from
    // the same Secret.
    let grpc = service["spec"]["ports"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["name"] == "grpc")
        .unwrap();
    let join = after(&w_args, "--join");
    assert_eq!(
        join,
        format!(
            "{}:{}",
            service["metadata"]["name"].as_str().unwrap(),
            grpc["port"]
        )
    );
    assert_eq!(grpc["targetPort"], "grpc");
    assert_eq!(
        port_of(after(&c_args, "--listen")),
        container_port(coordinator, "grpc")
    );
    let listen = after(&w_args, "--listen");
    assert_eq!(
        after(&w_args, "--advertise"),
        format!("$(POD_IP):{}", port_of(listen))
    );
    assert_eq!(port_of(listen), container_port(worker, "grpc"));
    assert_eq!(
        port_of(after(&c_args, "--status")),
        container_port(coordinator, "status")
    );
    let metrics = port_of(after(&c_args, "--metrics"));
    assert_eq!(metrics, container_port(coordinator, "metrics"));
    let annotations =
        &object(&objects, "Job", "sppm-coordinator")["spec"]["template"]["metadata"]["annotations"];
    assert_eq!(annotations["prometheus.io/port"], metrics.to_string());
    for c in [coordinator, worker] {
        let token = c["env"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["name"] == "SPPM_TOKEN")
            .unwrap();
        assert_eq!(token["valueFrom"]["secretKeyRef"]["name"], "sppm-token");
    }
    assert!(
        w_args.contains(&"--exit-when-done".to_string()),
        "workers end with the render"
    );
    let n = workers_job["spec"]["completions"].as_u64().unwrap() as usize;
    assert_eq!(n, 2, "the small overlay has two workers");

    // The same commands on loopback: the cluster's addresses become local
    // ones, the image's paths folders of this test.
    let dir = procs::scratch("deploy-small");
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let coordinator_addr = format!("127.0.0.1:{port}");
    let local = |a: &str| {
        a.replace(
            "/opt/sppm/scenes/",
            &format!("{}/", procs::repo().join("scenes").display()),
        )
        .replace("/data/", &format!("{}/", dir.display()))
    };
    let c_local: Vec<String> = with(
        &with(
            &with(&c_args, "--listen", &coordinator_addr),
            "--metrics",
            "127.0.0.1:0",
        ),
        "--status",
        "127.0.0.1:0",
    )
    .iter()
    .map(|a| local(a))
    .collect();
    let w_local = with(
        &with(&without(&w_args, "--advertise"), "--listen", "127.0.0.1:0"),
        "--join",
        &coordinator_addr,
    );
    let token = "deploy-test-token";
    let mut workers = Killed(Vec::new());
    for _ in 0..n {
        let w = procs::sppm_worker()
            .args(&w_local)
            .env("SPPM_TOKEN", token)
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap();
        workers.0.push(w);
    }
    // The workers wait for a coordinator that is not up yet (--join-wait).
    std::thread::sleep(std::time::Duration::from_millis(700));
    let mut coord = Killed(vec![
        procs::sppm()
            .args(&c_local)
            .env("SPPM_TOKEN", token)
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap(),
    ]);
    let status = exits(&mut coord.0[0], 600, "the coordinator");
    assert!(
        status.success(),
        "the coordinator's command failed: {status}"
    );
    let mut summary = String::new();
    use std::io::Read;
    let mut stdout = coord.0[0].stdout.take().unwrap();
    stdout.read_to_string(&mut summary).unwrap();
    assert!(
        summary.contains(&format!("on {n} workers")),
        "every worker took part: {summary}"
    );
    for (i, w) in workers.0.iter_mut().enumerate() {
        let s = exits(w, 60, "a worker (--exit-when-done)");
        assert!(s.success(), "worker {i} exited with {s}");
    }
    let out = std::path::PathBuf::from(local(after(&c_args, "--out")));

    // The render flags alone, with two local workers.
    let mut flags = c_args[2..].to_vec();
    for f in [
        "--out",
        "--checkpoint",
        "--listen",
        "--workers",
        "--metrics",
        "--status",
    ] {
        flags = without(&flags, f);
    }
    flags.retain(|a| a != "--resume-if-present");
    let reference = dir.join("two-local-workers.exr");
    let scene = local(&c_args[1]);
    let mut args = vec![
        "render".to_string(),
        scene,
        "--out".into(),
        reference.display().to_string(),
    ];
    args.extend(flags);
    args.extend(["--workers".to_string(), "2".to_string()]);
    let o = procs::sppm().args(&args).output().unwrap();
    assert!(
        o.status.success(),
        "sppm render --workers 2: {}",
        procs::stderr(&o)
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        std::fs::read(&reference).unwrap(),
        "the manifests' render differs from sppm render --workers 2"
    );
}
