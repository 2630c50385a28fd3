//! Workers on hosts of their own (`sppm_tests::netns`): each in a network
//! namespace of this machine, its link held to 200 Mbit/s each way by tc's
//! token bucket, so every byte crosses a shaped link with its own
//! addresses and routes. The hosts reach each other through the test's
//! namespace: with three workers and one root, each stripe's root relays
//! the other two's stripes of their partials, and the first worker begins
//! the other two's iterations (the radii with them), over shaped links. A
//! render across them must be the same bytes as on loopback. Needs root
//! and iproute2, as `.ci/run` has on this machine kind (benches/netns.sh
//! measures the same set-up). The faults of a network are in `chaos.rs`.

use sppm_tests::{netns, procs};

#[test]
fn a_render_across_network_namespaces_is_the_loopback_render() {
    let mut net = netns::Net::new();
    let token = format!("netns-{}", std::process::id());
    let workers: Vec<_> = (1..=3)
        .map(|i| net.host(i, Some("200mbit")).worker(&token))
        .collect();
    let addrs: Vec<&str> = workers.iter().map(|w| w.addr.as_str()).collect();
    assert!(addrs.iter().all(|a| a.starts_with("10.79.")), "{addrs:?}");

    let dir = procs::scratch("netns");
    let flags = [
        "--integrator",
        "sppm",
        "--iterations",
        "4",
        "--seed",
        "3",
        "--width",
        "32",
        "--height",
        "32",
        "--photon-batch",
        "100",
    ];
    let token_flag = ["--token", token.as_str()];
    let render = |out: &str, extra: &[&str]| {
        let stdout = procs::render(
            &procs::cornell(),
            &dir.join(out),
            &[&flags[..], extra, &token_flag].concat(),
        );
        (std::fs::read(dir.join(out)).unwrap(), stdout)
    };
    let (across, stdout) = render("across.exr", &["--connect", &addrs.join(",")]);
    // Every partial came up the tree: a child its relay could not reach
    // would be left out, and counted late.
    for a in &addrs {
        let w = procs::worker_counts(&stdout, a).expect("a summary line for each worker");
        assert_eq!((w.failed, w.late), (0, 0), "{a}: {stdout}");
    }
    let (here, _) = render("loopback.exr", &["--workers", "1"]);
    assert!(
        across == here,
        "the render across namespaces differs from loopback"
    );
    drop(workers);
    drop(net);
}
