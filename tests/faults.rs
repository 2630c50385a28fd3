//! Faults survived: a worker killed, a worker stalled past its deadline,
//! the wrong token. The image stays the fault-free one, bit for bit.

use sppm_tests::fault::{self, SETTINGS, cornell, finish, reference, signal, start};
use sppm_tests::procs::{self, Worker};
use std::time::Duration;

/// kill -9 of a worker in the middle of an iteration: the other finishes
/// the render, the fault is named with its cause, and the image is the
/// fault-free one.
#[test]
fn a_killed_worker_changes_nothing() {
    let dir = procs::scratch("fault-kill");
    let expected = reference(&dir);
    let (a, mut b) = (
        Worker::start(&["--threads", "1"]),
        Worker::start(&["--threads", "1"]),
    );
    let out = dir.join("killed.exr");
    let coord = start(&out, &["--connect", &format!("{},{}", a.addr, b.addr)]);
    std::thread::sleep(Duration::from_millis(700));
    b.child.kill().unwrap(); // SIGKILL
    let (o, stdout) = finish(coord);
    let killed =
        procs::worker_counts(&stdout, &b.addr).expect("a summary line for the killed worker");
    assert!(killed.failed >= 1, "no failure reported: {stdout}");
    // The fault is named down to its cause, not as a bare "transport error".
    let err = procs::stderr(&o);
    let named = err
        .lines()
        .filter(|l| l.contains(&b.addr) && l.contains("transport error"));
    assert!(
        named.clone().count() > 0
            && named
                .clone()
                .all(|l| !l.trim_end().ends_with("transport error")),
        "{err}"
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        expected,
        "the image differs from the fault-free one"
    );
}

/// A worker stopped with SIGSTOP past its deadline loses its batch to the
/// other; resumed with SIGCONT, its late answer is dropped. Same image.
#[test]
fn a_stalled_worker_loses_its_batch_and_its_late_answer_is_dropped() {
    let dir = procs::scratch("fault-stall");
    let expected = reference(&dir);
    let (a, b) = (
        Worker::start(&["--threads", "1"]),
        Worker::start(&["--threads", "1"]),
    );
    let out = dir.join("stalled.exr");
    let coord = start(
        &out,
        &[
            "--connect",
            &format!("{},{}", a.addr, b.addr),
            "--deadline",
            "0.5",
        ],
    );
    std::thread::sleep(Duration::from_millis(600));
    signal(b.child.id(), "-STOP");
    std::thread::sleep(Duration::from_millis(1500));
    signal(b.child.id(), "-CONT");
    let (_, stdout) = finish(coord);
    let stalled =
        procs::worker_counts(&stdout, &b.addr).expect("a summary line for the stalled worker");
    assert!(
        stalled.late >= 1,
        "the stalled worker was not marked late: {stdout}"
    );
    assert!(
        stalled.dropped >= 1,
        "the stalled worker's late answer was not dropped: {stdout}"
    );
    assert_eq!(
        stalled.failed, 0,
        "a stalled worker is late, not broken: {stdout}"
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        expected,
        "the image differs from the fault-free one"
    );
}

/// The one worker of a render, stopped past its deadline and resumed:
/// its late answers are the only ones there are, so they are taken, and
/// the jobs queued again for them are not sent again (a worker refuses
/// photons it already holds, which retired the render's one worker).
/// The render finishes with the same image.
#[test]
fn a_lone_stalled_worker_finishes_the_render() {
    let dir = procs::scratch("fault-lone-stall");
    let expected = reference(&dir);
    let a = Worker::start(&["--threads", "1"]);
    let out = dir.join("lone.exr");
    let coord = start(&out, &["--connect", &a.addr, "--deadline", "0.5"]);
    std::thread::sleep(Duration::from_millis(600));
    signal(a.child.id(), "-STOP");
    std::thread::sleep(Duration::from_millis(1500));
    signal(a.child.id(), "-CONT");
    let (o, stdout) = finish(coord);
    let counts = procs::worker_counts(&stdout, &a.addr).expect("a summary line for the worker");
    assert!(counts.late >= 1, "the worker was not marked late: {stdout}");
    assert_eq!(counts.failed, 0, "{stdout}\n{}", procs::stderr(&o));
    assert_eq!(
        std::fs::read(&out).unwrap(),
        expected,
        "the image differs from the fault-free one"
    );
}

/// A worker with a token serves no coordinator without it: a clear
/// Unauthenticated error, and with the token the render works.
#[test]
fn workers_serve_only_the_render_token() {
    let dir = procs::scratch("fault-token");
    let w = Worker::start(&["--token", "s3cret"]);
    let out = dir.join("t.exr");
    let short = ["--width", "16", "--height", "16", "--iterations", "1"];
    for (token, ok) in [
        (None, false),
        (Some("wrong"), false),
        (Some("s3cret"), true),
    ] {
        let mut cmd = procs::sppm();
        cmd.arg("render")
            .arg(cornell())
            .arg("--out")
            .arg(&out)
            .arg("--quiet")
            .args(short)
            .args(["--connect", &w.addr]);
        cmd.env_remove("SPPM_TOKEN");
        if let Some(t) = token {
            cmd.args(["--token", t]);
        }
        let o = cmd.output().unwrap();
        let err = procs::stderr(&o);
        assert_eq!(o.status.success(), ok, "token {token:?}: {err}");
        if !ok {
            assert!(
                err.contains("token") && err.lines().count() == 1,
                "token {token:?}: {err}"
            );
        }
    }
}

/// The coordinator killed with SIGKILL mid-render, then run again with the
/// same command line (`--resume-if-present`, as a restarted pod is), writes
/// the image of a run never interrupted; so does one stopped by SIGTERM
/// (which checkpoints on its way out, exit code 130) and resumed with
/// `--resume`.
#[test]
fn a_resumed_render_is_the_uninterrupted_one() {
    let dir = procs::scratch("fault-resume");
    let expected = reference(&dir);
    for (sig, name) in [("-KILL", "killed"), ("-TERM", "stopped")] {
        let ck = dir.join(format!("{name}.ckpt"));
        let out = dir.join(format!("{name}.exr"));
        let ckpt = ck.to_str().unwrap();
        let again = [
            "--checkpoint",
            ckpt,
            "--checkpoint-every",
            "5",
            "--resume-if-present",
        ];
        let first: &[&str] = if sig == "-KILL" { &again } else { &again[..4] };
        let coord = start(&out, &[&["--workers", "2"], first].concat());
        // The first checkpoint (iteration 5 of 60) says the render is under way.
        let waited = std::time::Instant::now();
        while !ck.exists() && waited.elapsed() < Duration::from_secs(60) {
            std::thread::sleep(Duration::from_millis(20));
        }
        signal(coord.id(), sig);
        let o = coord.wait_with_output().unwrap();
        if sig == "-TERM" {
            assert_eq!(o.status.code(), Some(130), "SIGTERM: {}", procs::stderr(&o));
            assert!(String::from_utf8_lossy(&o.stdout).contains("--resume"));
        }
        assert!(ck.exists(), "{name}: no checkpoint was written");
        let resumed: &[&str] = if sig == "-KILL" {
            &again
        } else {
            &["--resume", ckpt, "--checkpoint", ckpt]
        };
        let (o, stdout) = finish(start(&out, &[&["--workers", "2"], resumed].concat()));
        assert!(stdout.contains("60 iterations"), "{stdout}");
        // The signal came mid-render: the checkpoint is short of the end.
        let err = procs::stderr(&o);
        let at: u64 = err
            .lines()
            .find_map(|l| l.split(" at iteration ").nth(1))
            .and_then(|rest| rest.split(" of ").next())
            .and_then(|k| k.parse().ok())
            .unwrap_or_else(|| panic!("{name}: the resume did not say where it starts: {err}"));
        assert!(
            at > 0 && at < 60,
            "{name}: resumed at iteration {at}, not mid-render"
        );
        assert_eq!(
            std::fs::read(&out).unwrap(),
            expected,
            "{name} and resumed: the image differs"
        );
    }
}

/// A checkpoint of other settings or another scene is refused, by name.
#[test]
fn a_checkpoint_of_another_render_is_refused() {
    let dir = procs::scratch("fault-mismatch");
    let ck = dir.join("a.ckpt");
    let ckpt = ck.to_str().unwrap();
    finish(start(
        &dir.join("a.exr"),
        &[
            "--workers",
            "1",
            "--time-limit",
            "0.01",
            "--checkpoint",
            ckpt,
        ],
    ));
    let o = start(
        &dir.join("b.exr"),
        &["--workers", "1", "--resume", ckpt, "--alpha", "0.6"],
    )
    .wait_with_output()
    .unwrap();
    let err = procs::stderr(&o);
    assert!(
        !o.status.success() && err.contains("another render") && err.contains("--alpha"),
        "{err}"
    );
    let other = sppm_tests::gltf::write(&dir, "furnace.gltf", &sppm_tests::gltf::furnace(0.5, 1.0));
    let o = procs::sppm()
        .arg("render")
        .arg(&other)
        .arg("--out")
        .arg(dir.join("c.exr"))
        .arg("--quiet")
        .args(SETTINGS)
        .args(["--workers", "1", "--resume", ckpt])
        .output()
        .unwrap();
    let err = procs::stderr(&o);
    assert!(!o.status.success() && err.contains("the scene"), "{err}");
    std::fs::write(dir.join("junk.ckpt"), b"not a checkpoint").unwrap();
    let o = start(
        &dir.join("d.exr"),
        &[
            "--workers",
            "1",
            "--resume",
            dir.join("junk.ckpt").to_str().unwrap(),
        ],
    )
    .wait_with_output()
    .unwrap();
    assert!(
        !o.status.success() && procs::stderr(&o).contains("cannot read the checkpoint"),
        "{}",
        procs::stderr(&o)
    );
}

/// A worker joins a listening render mid-render (a worker without the
/// token is turned away), takes jobs, and is killed while the render
/// still runs: the summary counts its failure, and the image is the
/// fault-free one. 240 iterations (some 5 s here), so that the kill lands
/// mid-render on any machine this runs on; the test checks that it did.
#[test]
fn a_worker_joins_and_leaves_mid_render() {
    let dir = procs::scratch("fault-join");
    let mut settings = SETTINGS;
    settings[5] = "240";
    assert_eq!(settings[4], "--iterations");
    let expected_out = dir.join("reference.exr");
    finish(fault::start_with(
        &expected_out,
        &settings,
        &["--workers", "1"],
    ));
    let expected = std::fs::read(&expected_out).unwrap();
    let out = dir.join("joined.exr");
    let mut coord = fault::start_with(
        &out,
        &settings,
        &[
            "--workers",
            "1",
            "--listen",
            "127.0.0.1:0",
            "--token",
            "join-me",
        ],
    );
    let (addr, stderr) = fault::listening_addr(&mut coord);
    let mut joiner = Worker::start(&["--threads", "1", "--join", &addr, "--token", "join-me"]);
    // A worker without the render's token is turned away.
    let o = procs::sppm_worker()
        .args([
            "--listen",
            "127.0.0.1:0",
            "--join",
            &addr,
            "--token",
            "guess",
        ])
        .output()
        .unwrap();
    let err = procs::stderr(&o);
    assert!(
        !o.status.success() && err.contains("refused") && err.contains("token"),
        "{err}"
    );
    // Taken into the render, then a second of jobs.
    let joined = format!("sppm: worker {} joined", joiner.addr);
    while stderr
        .recv_timeout(Duration::from_secs(30))
        .expect("the coordinator never said the worker joined")
        != joined
    {}
    std::thread::sleep(Duration::from_millis(1000));
    assert!(
        coord.try_wait().unwrap().is_none(),
        "the render ended before the kill: the test needs a longer render"
    );
    joiner.child.kill().unwrap();
    let o = coord.wait_with_output().unwrap();
    assert!(o.status.success(), "sppm failed");
    let stdout = String::from_utf8_lossy(&o.stdout);
    let counts =
        procs::worker_counts(&stdout, &joiner.addr).expect("a summary line for the joiner");
    assert!(
        counts.jobs >= 1 && counts.failed >= 1,
        "the joined worker did no work, or its kill was not counted: {stdout}"
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        expected,
        "the image differs from the fault-free one"
    );
}

/// A worker whose deltas name a region outside the image is rejected (its
/// batches go to the other worker, it is retired as faulty) and the render
/// ends with the fault-free image.
#[test]
fn garbage_deltas_are_rejected_and_the_render_goes_on() {
    let dir = procs::scratch("fault-garbage");
    let expected = reference(&dir);
    let good = Worker::start(&["--threads", "1"]);
    let bad = Worker::start(&["--threads", "1", "--corrupt-deltas"]);
    let out = dir.join("garbage.exr");
    let (_, stdout) = finish(start(
        &out,
        &["--connect", &format!("{},{}", bad.addr, good.addr)],
    ));
    let faulty =
        procs::worker_counts(&stdout, &bad.addr).expect("a summary line for the faulty worker");
    assert_eq!(
        faulty.failed, 1,
        "the faulty worker was not retired: {stdout}"
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        expected,
        "the image differs from the fault-free one"
    );
}

/// A relay of the aggregation tree exits once it has taken its children's
/// partials, before answering: its own photons and theirs are lost with
/// it, the coordinator has them traced again, and the image is the
/// fault-free one. (Three workers and fan-in 2: the first, the one root,
/// relays the other two.)
#[test]
fn a_relay_killed_mid_iteration_changes_nothing() {
    let dir = procs::scratch("fault-relay");
    let expected = reference(&dir);
    let relay = Worker::start(&["--threads", "1", "--exit-after-relaying"]);
    let (b, c) = (
        Worker::start(&["--threads", "1"]),
        Worker::start(&["--threads", "1"]),
    );
    let out = dir.join("relay.exr");
    let workers = format!("{},{},{}", relay.addr, b.addr, c.addr);
    let (_, stdout) = finish(start(&out, &["--connect", &workers, "--fan-in", "2"]));
    let lost = procs::worker_counts(&stdout, &relay.addr).expect("a summary line for the relay");
    // Resting, then tried again and failing while the render goes on.
    assert!(lost.failed >= 1, "the relay's fault was not seen: {stdout}");
    assert_eq!(
        std::fs::read(&out).unwrap(),
        expected,
        "the image differs from the fault-free one"
    );
}

/// A relay's child that stalls on its partial is left out after 3/4 of the
/// relay's deadline and put on probation: the relay answers in time (it is
/// not late, and its own photons count), the child's photons are traced
/// again, and the image is the fault-free one. (Three workers, one root:
/// the first relays the other two.)
#[test]
fn a_stalled_child_is_left_out_and_its_relay_answers_in_time() {
    let dir = procs::scratch("fault-stalled-child");
    let expected = reference(&dir);
    let (a, b) = (
        Worker::start(&["--threads", "1"]),
        Worker::start(&["--threads", "1"]),
    );
    let c = Worker::start(&["--threads", "1", "--stall-first-partial-ms", "4000"]);
    let out = dir.join("stalled-child.exr");
    let workers = format!("{},{},{}", a.addr, b.addr, c.addr);
    let (_, stdout) = finish(start(&out, &["--connect", &workers, "--deadline", "2"]));
    let relay = procs::worker_counts(&stdout, &a.addr).expect("a summary line for the relay");
    assert_eq!(
        (relay.late, relay.failed),
        (0, 0),
        "the relay missed its deadline: {stdout}"
    );
    let child = procs::worker_counts(&stdout, &c.addr).expect("a summary line for the child");
    assert!(
        child.late >= 1,
        "the stalled child was not put on probation: {stdout}"
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        expected,
        "the image differs from the fault-free one"
    );
}

/// A relay's child whose `BeginIteration` stalls is left out after 3/4
/// of the relay's deadline and put on probation: the relay answers in
/// time, the camera pass is begun again without the child, and the image
/// is the fault-free one. (Three workers, one root: the first relays the
/// other two, and the radii come down to them with their
/// `BeginIteration`.)
#[test]
fn a_child_stalled_in_its_camera_pass_is_left_out_and_the_pass_begun_again() {
    let dir = procs::scratch("fault-stalled-begin");
    let expected = reference(&dir);
    let (a, b) = (
        Worker::start(&["--threads", "1"]),
        Worker::start(&["--threads", "1"]),
    );
    let c = Worker::start(&["--threads", "1", "--stall-first-begin-ms", "4000"]);
    let out = dir.join("stalled-begin.exr");
    let workers = format!("{},{},{}", a.addr, b.addr, c.addr);
    let (_, stdout) = finish(start(&out, &["--connect", &workers, "--deadline", "2"]));
    let relay = procs::worker_counts(&stdout, &a.addr).expect("a summary line for the relay");
    assert_eq!(
        (relay.late, relay.failed),
        (0, 0),
        "the relay missed its deadline: {stdout}"
    );
    let child = procs::worker_counts(&stdout, &c.addr).expect("a summary line for the child");
    assert!(
        child.late >= 1,
        "the stalled child was not put on probation: {stdout}"
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        expected,
        "the image differs from the fault-free one"
    );
}

/// A peer that accepts the connection and never answers (a hung process,
/// a wrong service behind the port) is named within the Hello deadline
/// (10 s), not waited for: before, the render hung on it for ever.
#[test]
fn a_peer_that_never_answers_is_named_within_its_deadline() {
    let dir = procs::scratch("fault-silent");
    // The kernel completes the handshakes of a listening socket's backlog;
    // nothing here ever reads or writes.
    let silent = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = silent.local_addr().unwrap().to_string();
    // Built first, so that the time is the render's alone.
    procs::bin_dir();
    let started = std::time::Instant::now();
    let o = procs::sppm()
        .args(["render", "--quiet", "--connect", &addr, "--out"])
        .arg(dir.join("x.exr"))
        .arg(procs::cornell())
        .output()
        .unwrap();
    let err = procs::stderr(&o);
    assert!(!o.status.success(), "{err}");
    assert!(
        err.contains(&addr) && err.contains("did not answer Hello within 10 s"),
        "{err}"
    );
    // Ended by the deadline: not before it (the Hello was waited for),
    // and not long after (nothing else waited on the peer). The upper
    // bound leaves 10 s for a loaded machine's start-up and scene load.
    let took = started.elapsed().as_secs_f64();
    assert!(
        (9.5..20.0).contains(&took),
        "refused after {took:.1} s, for a Hello deadline of 10 s"
    );
    drop(silent);
}

/// The divided camera pass under faults: a worker killed while it traces
/// its share of the visible points (in `BeginIteration`), one killed
/// once it has answered its share and is sent the others' (in
/// `ShareVisiblePoints`), a relay killed before it passes the points on
/// to its children, and a relay that exits once it has taken its
/// children's partials. Each time the pass is begun again without the
/// worker lost, and the image is the fault-free one (traced whole).
#[test]
fn a_worker_killed_holding_its_share_of_the_camera_pass_changes_nothing() {
    let dir = procs::scratch("fault-divided");
    let expected = reference(&dir);
    let divided = ["--camera-pass", "divided"];
    for (name, dying, others, tree) in [
        (
            "tracing-its-share",
            &["--crash-on", "BeginIteration:3"][..],
            1,
            false,
        ),
        (
            "taking-the-points",
            &["--crash-on", "ShareVisiblePoints:3"][..],
            1,
            false,
        ),
        (
            "relay-passing-the-points",
            &["--crash-on", "ShareVisiblePoints:4"][..],
            2,
            true,
        ),
        (
            "relay-taking-partials",
            &["--exit-after-relaying"][..],
            2,
            true,
        ),
    ] {
        let lost = Worker::start(&[&["--threads", "1"][..], dying].concat());
        let rest: Vec<Worker> = (0..others)
            .map(|_| Worker::start(&["--threads", "1"]))
            .collect();
        let addrs: Vec<&str> = std::iter::once(&lost)
            .chain(&rest)
            .map(|w| w.addr.as_str())
            .collect();
        let workers = addrs.join(",");
        let out = dir.join(format!("{name}.exr"));
        let fan_in: &[&str] = if tree {
            &["--fan-in", "2"]
        } else {
            &["--fan-in", "0"]
        };
        let (_, stdout) = finish(start(
            &out,
            &[&["--connect", &workers][..], fan_in, &divided].concat(),
        ));
        let counts = procs::worker_counts(&stdout, &lost.addr).expect("a summary line");
        assert!(
            counts.failed >= 1,
            "{name}: the fault was not seen: {stdout}"
        );
        assert!(
            std::fs::read(&out).unwrap() == expected,
            "{name}: the image differs from the fault-free one"
        );
    }
}
