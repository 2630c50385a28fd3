//! Workers on hosts of their own: each in a network namespace of this
//! machine, joined to the test's by a veth pair whose both ends tc's token
//! bucket (tbf) holds to 200 Mbit/s, so every byte crosses a shaped link
//! with its own addresses and routes. Each namespace routes through the
//! test's (IP forwarding on while the test runs), so that the workers reach
//! each other too: with three workers and one root, each stripe's root
//! relays the other two's stripes of their partials, and the first worker
//! begins the other two's iterations (the radii with them), over shaped
//! links. A render across them must be the same bytes as on loopback. Needs root and
//! iproute2, as `.ci/run` has on this machine kind (benches/netns.sh
//! measures the same set-up).

use sppm_tests::procs;
use std::io::BufRead;
use std::process::Command;

/// Runs `ip ARGS` (or another tool), failing the test with what it said.
fn run(tool: &str, args: &[&str]) {
    let o = Command::new(tool)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{tool}: {e} (iproute2 is needed)"));
    assert!(
        o.status.success(),
        "{tool} {}: {} (this test needs root)",
        args.join(" "),
        procs::stderr(&o)
    );
}

/// Namespaces and links made here, removed when dropped, and IP
/// forwarding as it was before, put back.
struct Hosts {
    names: Vec<String>,
    links: Vec<String>,
    forward: Option<String>,
}

const FORWARD: &str = "/proc/sys/net/ipv4/ip_forward";

impl Drop for Hosts {
    fn drop(&mut self) {
        if let Some(f) = &self.forward {
            let _ = std::fs::write(FORWARD, f);
        }
        for n in &self.names {
            let _ = Command::new("ip").args(["netns", "del", n]).status();
        }
        for l in &self.links {
            let _ = Command::new("ip").args(["link", "del", l]).status();
        }
    }
}

/// A worker inside namespace `ns`, listening on `ip`; killed when dropped.
struct NsWorker(std::process::Child, String);

impl Drop for NsWorker {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

fn start_worker(ns: &str, ip: &str, token: &str) -> NsWorker {
    let bin = procs::bin_dir().join("sppm-worker");
    let mut child = Command::new("ip")
        .args(["netns", "exec", ns])
        .arg(&bin)
        .args(["--listen", &format!("{ip}:0"), "--threads", "1"])
        .env("SPPM_TOKEN", token)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("start sppm-worker in its namespace");
    let mut line = String::new();
    std::io::BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    NsWorker(child, line.trim().to_string())
}

#[test]
fn a_render_across_network_namespaces_is_the_loopback_render() {
    let tag = std::process::id() % 100_000;
    let mut hosts = Hosts {
        names: Vec::new(),
        links: Vec::new(),
        forward: std::fs::read_to_string(FORWARD).ok(),
    };
    std::fs::write(FORWARD, "1").expect("IP forwarding on (this test needs root)");
    let token = format!("netns-{tag}");
    let mut workers = Vec::new();
    for i in 1..=3 {
        let (ns, link) = (format!("sppm-t{tag}-{i}"), format!("st{tag}v{i}"));
        let (here, there) = (format!("10.79.{i}.1"), format!("10.79.{i}.2"));
        run("ip", &["netns", "add", &ns]);
        hosts.names.push(ns.clone());
        run(
            "ip",
            &[
                "link", "add", &link, "type", "veth", "peer", "name", "eth0", "netns", &ns,
            ],
        );
        hosts.links.push(link.clone());
        run("ip", &["addr", "add", &format!("{here}/24"), "dev", &link]);
        run("ip", &["link", "set", &link, "up"]);
        let inside = |args: &[&str]| {
            let mut a = vec!["netns", "exec", &ns, "ip"];
            a.extend_from_slice(args);
            run("ip", &a);
        };
        inside(&["addr", "add", &format!("{there}/24"), "dev", "eth0"]);
        inside(&["link", "set", "eth0", "up"]);
        inside(&["link", "set", "lo", "up"]);
        inside(&["route", "add", "default", "via", &here]);
        let tbf = [
            "root", "tbf", "rate", "200mbit", "burst", "256kb", "latency", "50ms",
        ];
        run("tc", &[&["qdisc", "add", "dev", &link][..], &tbf].concat());
        run(
            "ip",
            &[
                &["netns", "exec", &ns, "tc", "qdisc", "add", "dev", "eth0"][..],
                &tbf,
            ]
            .concat(),
        );
        workers.push(start_worker(&ns, &there, &token));
    }
    let addrs: Vec<&str> = workers.iter().map(|w| w.1.as_str()).collect();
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
    drop(hosts);
}
