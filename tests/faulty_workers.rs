//! Faults that cost no more than they should: a worker whose call fails
//! with a fault that may pass rests and comes back; a worker that is wrong
//! (refusing what the others take, describing a scene no scene can be) is
//! retired or left out, not obeyed; the path tracer takes workers that
//! join mid-render. The image is the fault-free one, bit for bit.

use sppm_tests::fault::{self, finish, start};
use sppm_tests::procs::{self, Worker};

/// The fault-free image (one spawned worker), rendered once for the tests
/// of this file.
fn expected() -> &'static [u8] {
    static IMAGE: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    IMAGE.get_or_init(|| sppm_tests::fault::reference(&procs::scratch("faulty-reference")))
}

/// A worker whose first photon batch fails as UNAVAILABLE (what a reset
/// connection or a restarted worker gives) rests a second, is given the
/// scene again, and traces on: before, one such fault retired it for the
/// render. Its batch went to the other worker at once.
#[test]
fn a_transient_fault_rests_the_worker_and_it_comes_back() {
    let dir = procs::scratch("faulty-transient");
    let expected = expected();
    let flaky = Worker::start(&["--threads", "1", "--fail-first-calls", "1"]);
    let good = Worker::start(&["--threads", "1"]);
    let out = dir.join("transient.exr");
    let (o, stdout) = finish(start(
        &out,
        &["--connect", &format!("{},{}", flaky.addr, good.addr)],
    ));
    let c =
        procs::worker_counts(&stdout, &flaky.addr).expect("a summary line for the flaky worker");
    assert_eq!(c.failed, 1, "{stdout}");
    // 60 iterations of 20 batches: retired after its first, it would have
    // done none.
    assert!(c.jobs >= 100, "the worker did not come back: {stdout}");
    assert!(
        !procs::stderr(&o).contains("retired"),
        "{}",
        procs::stderr(&o)
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        *expected,
        "the image differs from the fault-free one"
    );
}

/// A worker that refuses every iteration as invalid, while the other
/// takes its share: before, the one refusal ended the render ("the workers
/// refused the request"). Now the refuser is retired, named, and the
/// other renders the fault-free image.
#[test]
fn a_worker_refusing_what_the_others_take_is_retired_not_obeyed() {
    let dir = procs::scratch("faulty-refuser");
    let expected = expected();
    let refuser = Worker::start(&["--threads", "1", "--refuse-begin"]);
    let good = Worker::start(&["--threads", "1"]);
    let out = dir.join("refuser.exr");
    let (o, stdout) = finish(start(
        &out,
        &["--connect", &format!("{},{}", refuser.addr, good.addr)],
    ));
    let err = procs::stderr(&o);
    assert!(
        err.contains(&format!(
            "worker {} retired: injected refusal",
            refuser.addr
        )),
        "{err}"
    );
    let c = procs::worker_counts(&stdout, &refuser.addr).expect("a summary line for the refuser");
    assert_eq!((c.failed, c.jobs), (1, 0), "{stdout}");
    assert_eq!(
        std::fs::read(&out).unwrap(),
        *expected,
        "the image differs from the fault-free one"
    );
}

/// The first worker describes the scene with an infinite diameter (which
/// sizes the default radii): before, the render took its word and
/// failed. Now it is left out, named, and the others' description is used.
#[test]
fn a_worker_describing_an_impossible_scene_is_left_out() {
    let dir = procs::scratch("faulty-diameter");
    let expected = expected();
    let liar = Worker::start(&["--threads", "1", "--infinite-diameter"]);
    let good = Worker::start(&["--threads", "1"]);
    let out = dir.join("diameter.exr");
    let (o, _) = finish(start(
        &out,
        &["--connect", &format!("{},{}", liar.addr, good.addr)],
    ));
    let err = procs::stderr(&o);
    assert!(
        err.contains(&format!("worker {}", liar.addr))
            && err.contains("scene_diameter inf")
            && err.contains("left out"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        *expected,
        "the image differs from the fault-free one"
    );
}

/// Workers of another build: one speaking another protocol, one whose
/// numerics differ (its photons would add up to neither build's image).
/// Each is left out by name, with the versions, and the render is the
/// fault-free one on the worker of this build; with only those two, the
/// render fails naming both.
#[test]
fn workers_of_another_build_are_left_out_by_name() {
    let dir = procs::scratch("faulty-build");
    use sppm_proto::{NUMERICS_VERSION, PROTOCOL_VERSION};
    let (old, new) = (PROTOCOL_VERSION - 1, NUMERICS_VERSION + 1);
    let protocol = Worker::start(&["--threads", "1", "--announce-protocol", &old.to_string()]);
    let numerics = Worker::start(&["--threads", "1", "--announce-numerics", &new.to_string()]);
    let good = Worker::start(&["--threads", "1"]);
    let out = dir.join("build.exr");
    let all = format!("{},{},{}", protocol.addr, numerics.addr, good.addr);
    let (o, _) = finish(start(&out, &["--connect", &all]));
    let err = procs::stderr(&o);
    let protocol_named = format!(
        "worker {}: speaks protocol {old}, this coordinator {PROTOCOL_VERSION}",
        protocol.addr
    );
    let numerics_named = format!(
        "worker {}: computes numerics version {new}, this coordinator {NUMERICS_VERSION}",
        numerics.addr
    );
    assert!(
        err.contains(&protocol_named) && err.contains(&numerics_named),
        "{err}"
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        *expected(),
        "the image differs from the fault-free one"
    );
    let none = dir.join("none.exr");
    let bad = format!("{},{}", protocol.addr, numerics.addr);
    let o = start(&none, &["--connect", &bad])
        .wait_with_output()
        .unwrap();
    let err = procs::stderr(&o);
    assert!(!o.status.success() && !none.exists(), "{err}");
    assert!(
        err.contains(&protocol_named) && err.contains(&numerics_named),
        "{err}"
    );
}

/// The path tracer with `--listen`: tiles go out in waves, and a worker
/// that joins mid-render takes tiles of the later waves. Before, the
/// tiles went out in one run that never looked at the joiners.
#[test]
fn the_path_tracer_takes_a_worker_that_joins_mid_render() {
    let dir = procs::scratch("faulty-pt-join");
    let pt = [
        "--integrator",
        "pt",
        "--spp",
        "8192",
        "--width",
        "32",
        "--height",
        "24",
        "--tile-size",
        "4",
        "--seed",
        "5",
    ];
    let run = |out: &std::path::Path, extra: &[&str]| fault::start_with(out, &pt, extra);
    let alone = dir.join("alone.exr");
    finish(run(&alone, &["--workers", "1"]));
    let out = dir.join("joined.exr");
    let mut coord = run(
        &out,
        &[
            "--workers",
            "1",
            "--listen",
            "127.0.0.1:0",
            "--token",
            "pt-join",
        ],
    );
    let (addr, _stderr) = fault::listening_addr(&mut coord);
    let joiner = Worker::start(&["--threads", "1", "--join", &addr, "--token", "pt-join"]);
    let o = coord.wait_with_output().unwrap();
    assert!(o.status.success(), "sppm failed");
    let stdout = String::from_utf8_lossy(&o.stdout);
    let c = procs::worker_counts(&stdout, &joiner.addr);
    assert!(
        c.is_some_and(|c| c.jobs >= 1),
        "the joined worker took no tile: {stdout}"
    );
    assert_eq!(
        std::fs::read(&out).unwrap(),
        std::fs::read(&alone).unwrap(),
        "the image differs from the one worker's"
    );
}

/// A joiner stopped (SIGSTOP) as soon as it has joined, before or while
/// it loads the scene: the render keeps its time limit, give or take one
/// deadline's floor (5 s, should the joiner have loaded and taken a batch
/// first). Before, a joiner that stopped answering after its Hello stalled
/// the whole render until it was continued.
#[test]
fn a_joiner_that_stops_after_joining_does_not_stall_the_render() {
    let dir = procs::scratch("faulty-stopped-joiner");
    let out = dir.join("stopped.exr");
    let mut coord = fault::start_with(
        &out,
        &[
            "--width",
            "32",
            "--height",
            "24",
            "--photons-per-iteration",
            "2000",
        ],
        &[
            "--time-limit",
            "3",
            "--workers",
            "1",
            "--listen",
            "127.0.0.1:0",
            "--token",
            "stop-me",
        ],
    );
    let (addr, lines) = fault::listening_addr(&mut coord);
    // From here, not from the spawn: the first spawn may build the binaries.
    let started = std::time::Instant::now();
    let joiner = Worker::start(&["--threads", "1", "--join", &addr, "--token", "stop-me"]);
    let joined = format!("sppm: worker {} joined", joiner.addr);
    while let Ok(line) = lines.recv_timeout(std::time::Duration::from_secs(30)) {
        if line == joined {
            break;
        }
    }
    fault::signal(joiner.child.id(), "-STOP");
    let o = coord.wait_with_output();
    let took = started.elapsed().as_secs_f64();
    fault::signal(joiner.child.id(), "-CONT");
    assert!(o.unwrap().status.success(), "sppm failed");
    assert!(
        took < 3.0 + 5.0 + 4.0,
        "the render took {took:.1} s for a 3 s limit"
    );
}

/// A worker's address joined twice (a second joiner advertising the first
/// one's address, while the first waits to be taken in or works): the
/// second Join is answered "already joining", or the render, finding the
/// address in it already, does not take it again. Taken twice, it would
/// be given two shares of the work.
#[test]
fn an_address_that_joins_twice_is_taken_once() {
    let dir = procs::scratch("faulty-join-twice");
    let mut settings = fault::SETTINGS.to_vec();
    settings.extend([
        "--workers",
        "1",
        "--listen",
        "127.0.0.1:0",
        "--token",
        "twice",
    ]);
    let mut coord = procs::sppm()
        .arg("render")
        .arg(fault::cornell())
        .arg("--out")
        .arg(dir.join("twice.exr"))
        .arg("--quiet")
        .args(&settings)
        .env("RUST_LOG", "sppm_coordinator=info")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let (addr, lines) = fault::listening_addr(&mut coord);
    let first = Worker::start(&["--threads", "1", "--join", &addr, "--token", "twice"]);
    let joined = format!("sppm: worker {} joined", first.addr);
    while let Ok(line) = lines.recv_timeout(std::time::Duration::from_secs(30)) {
        if line == joined {
            break;
        }
    }
    let mut second = procs::sppm_worker()
        .args(["--listen", "127.0.0.1:0", "--threads", "1", "--join", &addr])
        .args(["--advertise", &first.addr, "--token", "twice"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let o = coord.wait_with_output();
    let _ = second.kill();
    let second_said = procs::stderr(&second.wait_with_output().unwrap());
    assert!(o.unwrap().status.success(), "sppm failed");
    // Until its standard error closes: what it said after the last read.
    let coordinator_said: Vec<String> = lines.iter().collect();
    let again = coordinator_said
        .iter()
        .any(|l| l.contains("joined again; already in the render") && l.contains(&first.addr));
    assert!(
        second_said.contains("already joining") || again,
        "the second join of {} was taken: {second_said}\n{}",
        first.addr,
        coordinator_said.join("\n")
    );
}
