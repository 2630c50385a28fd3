//! Work for nobody (issue 45, class 8): with the coordinator ended in the
//! middle of a long pt render, its local worker went on tracing the call
//! in flight at full CPU for over a minute, and SIGTERM did not stop it
//! (the worker waited for its calls however long; `timeout` signals the
//! whole process group). A call whose caller is gone now stops its work
//! within a second or two, and SIGTERM waits for calls in flight for
//! `--grace` seconds at most.

use sppm_tests::fault::signal;
use sppm_tests::procs::{self, Worker};
use std::os::unix::process::CommandExt;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

/// Seconds of CPU `pid` has used (user and system).
fn cpu_seconds(pid: u32) -> f64 {
    let stat = std::fs::read_to_string(format!("/proc/{pid}/stat")).unwrap();
    // The fields after the command's closing parenthesis: utime and stime
    // are the 12th and 13th of them, in clock ticks (100 a second).
    let rest = &stat[stat.rfind(')').unwrap() + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    (f[11].parse::<f64>().unwrap() + f[12].parse::<f64>().unwrap()) / 100.0
}

/// Waits up to `limit` for `child` to exit; whether it did.
fn exits_within(child: &mut Child, limit: Duration) -> bool {
    let start = Instant::now();
    while start.elapsed() < limit {
        if child.try_wait().unwrap().is_some() {
            return true;
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    false
}

/// A pt render of 100,000 samples a pixel (minutes of work) with `extra`.
fn long_render(out: &std::path::Path, extra: &[&str]) -> Command {
    let mut c = procs::sppm();
    c.arg("render")
        .arg(procs::cornell())
        .arg("--out")
        .arg(out)
        .args(["--quiet", "--integrator", "pt", "--spp", "100000"])
        .args(["--width", "64", "--height", "64"])
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::null());
    c
}

/// A worker started by hand, its coordinator killed (SIGKILL) during a
/// long tile: the worker is idle within a second or two, still serves the
/// next render, and exits at once on SIGTERM with nothing in flight.
#[test]
fn a_call_whose_caller_is_gone_stops_its_work() {
    let dir = procs::scratch("cancel-caller-gone");
    let mut w = Worker::start(&["--token", "gone", "--threads", "2"]);
    let mut coord = long_render(
        &dir.join("a.exr"),
        &["--connect", &w.addr, "--token", "gone"],
    )
    .spawn()
    .unwrap();
    std::thread::sleep(Duration::from_secs(2));
    let busy = cpu_seconds(w.child.id());
    assert!(
        busy > 0.5,
        "the worker was not tracing yet ({busy} s of CPU)"
    );
    coord.kill().unwrap();
    coord.wait().unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let before = cpu_seconds(w.child.id());
    std::thread::sleep(Duration::from_secs(2));
    let used = cpu_seconds(w.child.id()) - before;
    assert!(
        used < 0.3,
        "the worker used {used} s of CPU in 2 s with no caller"
    );
    let o = procs::sppm()
        .arg("render")
        .arg(procs::cornell())
        .arg("--out")
        .arg(dir.join("b.exr"))
        .args([
            "--quiet",
            "--integrator",
            "pt",
            "--spp",
            "2",
            "--width",
            "16",
        ])
        .args(["--connect", &w.addr, "--token", "gone"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", procs::stderr(&o));
    signal(w.child.id(), "-TERM");
    assert!(
        exits_within(&mut w.child, Duration::from_secs(3)),
        "no exit on SIGTERM"
    );
}

/// SIGTERM to the coordinator's whole process group (as `timeout` sends
/// it) during a long tile: the coordinator and its local worker are both
/// gone within a few seconds.
#[test]
fn sigterm_to_the_group_ends_the_local_worker_too() {
    let dir = procs::scratch("cancel-group");
    let mut coord = long_render(&dir.join("a.exr"), &["--workers", "1"])
        .process_group(0)
        .spawn()
        .unwrap();
    let pgid = coord.id();
    std::thread::sleep(Duration::from_secs(3));
    let workers = |pgid: u32| -> Vec<u32> {
        let o = Command::new("pgrep")
            .args(["-g", &pgid.to_string(), "sppm-worker"])
            .output()
            .unwrap();
        String::from_utf8_lossy(&o.stdout)
            .lines()
            .filter_map(|l| l.trim().parse().ok())
            .collect()
    };
    let local = workers(pgid);
    assert_eq!(local.len(), 1, "expected one local worker in the group");
    let group = format!("-{pgid}");
    let sent = Command::new("kill")
        .args(["-TERM", "--", &group])
        .status()
        .unwrap();
    assert!(sent.success(), "kill -TERM -- {group}");
    assert!(
        exits_within(&mut coord, Duration::from_secs(5)),
        "the coordinator lived on"
    );
    let start = Instant::now();
    while start.elapsed() < Duration::from_secs(5)
        && std::path::Path::new(&format!("/proc/{}", local[0])).exists()
    {
        std::thread::sleep(Duration::from_millis(100));
    }
    let alive = std::fs::read_to_string(format!("/proc/{}/stat", local[0]))
        .map(|s| !s.contains(") Z "))
        .unwrap_or(false);
    assert!(
        !alive,
        "the local worker was still running 5 s after SIGTERM"
    );
}

/// SIGTERM to a worker with a long call in flight whose caller is alive:
/// it waits `--grace` seconds for it, no longer.
#[test]
fn sigterm_waits_for_calls_in_flight_for_the_grace_only() {
    let dir = procs::scratch("cancel-grace");
    let mut w = Worker::start(&["--token", "grace", "--grace", "1"]);
    let mut coord = long_render(
        &dir.join("a.exr"),
        &["--connect", &w.addr, "--token", "grace"],
    )
    .spawn()
    .unwrap();
    std::thread::sleep(Duration::from_secs(2));
    let t = Instant::now();
    signal(w.child.id(), "-TERM");
    assert!(
        exits_within(&mut w.child, Duration::from_secs(4)),
        "the worker outlived its grace"
    );
    assert!(
        t.elapsed() >= Duration::from_millis(900),
        "it did not wait for its call"
    );
    let _ = coord.kill();
    let _ = coord.wait();
}
