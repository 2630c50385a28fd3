//! The faults of a real network, on hosts of their own
//! (`sppm_tests::netns`): packets lost at random, a worker cut off in the
//! middle of a render (its connections left open, nothing reset), an
//! address that swallows every packet from the start. The render finishes,
//! the image is the fault-free one bit for bit, and what was cut off is
//! named. Needs root, iproute2 and nftables, as `.ci/run` installs.

use sppm_tests::fault::{SETTINGS, finish, reference, start, start_with};
use sppm_tests::{netns, procs};
use std::time::{Duration, Instant};

/// Workers on hosts of their own, each with this process's token; the
/// workers stop before their hosts go (fields drop in order).
struct OnHosts {
    addrs: Vec<String>,
    token: String,
    hosts: Vec<netns::Host>,
    _workers: Vec<netns::NsWorker>,
    _net: netns::Net,
}

impl OnHosts {
    /// `n` hosts, their links held to `rate` if given.
    fn new(n: u8, rate: Option<&str>) -> OnHosts {
        let mut net = netns::Net::new();
        let token = format!("chaos-{}", std::process::id());
        let hosts: Vec<_> = (1..=n).map(|i| net.host(i, rate)).collect();
        let workers: Vec<_> = hosts.iter().map(|h| h.worker(&token)).collect();
        OnHosts {
            addrs: workers.iter().map(|w| w.addr.clone()).collect(),
            token,
            hosts,
            _workers: workers,
            _net: net,
        }
    }

    /// `--connect` every worker, with the token.
    fn flags(&self) -> [String; 4] {
        [
            "--connect".into(),
            self.addrs.join(","),
            "--token".into(),
            self.token.clone(),
        ]
    }
}

/// Three workers whose every packet, in and out, has a 3% chance of being
/// dropped: TCP's retransmissions cost time, never a byte of the image.
#[test]
fn lossy_links_change_nothing_but_time() {
    let dir = procs::scratch("chaos-loss");
    let expected = reference(&dir);
    let w = OnHosts::new(3, Some("200mbit"));
    for h in &w.hosts {
        h.lose(3);
    }
    let addrs: Vec<&str> = w.addrs.iter().map(String::as_str).collect();
    let flags = w.flags();
    let flags: Vec<&str> = flags.iter().map(String::as_str).collect();
    let out = dir.join("lossy.exr");
    let (_, stdout) = finish(start(&out, &flags));
    for a in &addrs {
        let w = procs::worker_counts(&stdout, a).expect("a summary line for each worker");
        assert!(w.jobs > 0, "{a} did no job: {stdout}");
    }
    assert!(
        std::fs::read(&out).unwrap() == expected,
        "the render over lossy links differs from the fault-free one"
    );
}

/// One of three workers cut off from everyone (the coordinator and the
/// other workers, whose partials it relays) in the middle of the render:
/// its jobs go to the others when it misses their deadline, its relay's
/// children go around it, and the render ends without it.
#[test]
fn a_worker_cut_off_mid_render_changes_nothing() {
    let dir = procs::scratch("chaos-cut");
    let expected = reference(&dir);
    let w = OnHosts::new(3, None);
    let addrs: Vec<&str> = w.addrs.iter().map(String::as_str).collect();
    let flags = w.flags();
    let flags: Vec<&str> = flags.iter().map(String::as_str).collect();
    let out = dir.join("cut.exr");
    let began = Instant::now();
    let coord = start(&out, &flags);
    std::thread::sleep(Duration::from_millis(1500));
    w.hosts[1].cut();
    let (o, stdout) = finish(coord);
    let took = began.elapsed();
    let cut = procs::worker_counts(&stdout, addrs[1]).expect("a summary line for the cut worker");
    assert!(
        cut.late + cut.failed >= 1,
        "the cut worker missed nothing: {stdout}\n{}",
        procs::stderr(&o)
    );
    assert!(
        std::fs::read(&out).unwrap() == expected,
        "the render with a worker cut off differs from the fault-free one"
    );
    eprintln!("rendered in {took:?} with a worker cut off: {stdout}");
}

/// A worker cut off for two seconds, then reachable again: it is not
/// given up on, TCP gets its held-up answers through, and it works on.
#[test]
fn a_worker_cut_off_and_healed_comes_back() {
    let dir = procs::scratch("chaos-heal");
    let mut settings = SETTINGS;
    let at = settings.iter().position(|s| *s == "--iterations").unwrap();
    settings[at + 1] = "150";
    let expected_out = dir.join("reference.exr");
    finish(start_with(&expected_out, &settings, &["--workers", "1"]));
    let w = OnHosts::new(2, None);
    let addrs: Vec<&str> = w.addrs.iter().map(String::as_str).collect();
    let flags = w.flags();
    let flags: Vec<&str> = flags.iter().map(String::as_str).collect();
    let out = dir.join("healed.exr");
    let coord = start_with(&out, &settings, &flags);
    std::thread::sleep(Duration::from_millis(1500));
    w.hosts[1].cut();
    std::thread::sleep(Duration::from_millis(2000));
    w.hosts[1].heal();
    let (_, stdout) = finish(coord);
    let count = |a| procs::worker_counts(&stdout, a).expect("a summary line for each worker");
    let (good, cut) = (count(addrs[0]), count(addrs[1]));
    // What the cut costs depends on where it falls: in a photon pass, its
    // jobs are copied to the other and its held-up answers dropped; in a
    // camera pass (a broadcast, no copies) the iteration waits for it,
    // within the deadline (at least 5 s).
    eprintln!("cut for 2 s: {stdout}");
    // Cut off for good at 1.5 s of about 8 s, it would have done about a
    // fifth of the other's jobs.
    assert!(
        cut.jobs * 2 > good.jobs,
        "the cut worker did not come back to work: {stdout}"
    );
    assert!(
        std::fs::read(&out).unwrap() == std::fs::read(&expected_out).unwrap(),
        "the render with a worker cut off and healed differs from the fault-free one"
    );
}

/// An address that swallows every packet from the start, named among two
/// good ones: it costs its connect timeout once, is named with the cause
/// and left out, and the two others make the fault-free image.
#[test]
fn an_address_that_swallows_every_packet_is_named_and_left_out() {
    let dir = procs::scratch("chaos-hole");
    let expected = reference(&dir);
    let w = OnHosts::new(3, None);
    w.hosts[2].cut();
    let addrs: Vec<&str> = w.addrs.iter().map(String::as_str).collect();
    let flags = w.flags();
    let flags: Vec<&str> = flags.iter().map(String::as_str).collect();
    let out = dir.join("hole.exr");
    let began = Instant::now();
    let (o, stdout) = finish(start(&out, &flags));
    let took = began.elapsed();
    let err = procs::stderr(&o);
    assert!(
        err.lines().any(|l| l.contains(addrs[2])
            && l.contains("cannot connect")
            && l.contains("left out of the render")),
        "the black hole is not named: {err}"
    );
    for a in &addrs[..2] {
        let w = procs::worker_counts(&stdout, a).expect("a summary line for each good worker");
        assert!(w.jobs > 0, "{a} did no job: {stdout}");
    }
    assert!(
        std::fs::read(&out).unwrap() == expected,
        "the render without the black hole differs from the fault-free one"
    );
    eprintln!("rendered in {took:?} beside a black hole");
}
