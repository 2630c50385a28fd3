//! Hosts of their own for the tests: each a network namespace of this
//! machine, joined to the test's (the root namespace) by a veth pair, with
//! its own address and a default route through the test's, so hosts reach
//! each other too (IP forwarding on while a [`Net`] lives).
//!
//! Faults of the network come from nftables rules inside a host's
//! namespace: a share of packets dropped at random each way (loss), every
//! packet dropped (a partition, or from the start a black hole). This
//! machine kind's kernel has no netem ("Specified qdisc kind is unknown")
//! nor tc classifiers, so there is no added latency: the links are slowed
//! only by tc's token bucket (tbf), which queues what exceeds the rate.
//! Needs root, iproute2 and nftables, as `.ci/run` installs.

use crate::procs;
use std::io::{BufRead, Write};
use std::process::{Command, Stdio};
use std::sync::{Mutex, MutexGuard};

/// Runs `tool ARGS`, failing the test with what it said.
pub fn run(tool: &str, args: &[&str]) {
    let o = Command::new(tool)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{tool}: {e} (iproute2 and nftables are needed)"));
    assert!(
        o.status.success(),
        "{tool} {}: {} (this test needs root)",
        args.join(" "),
        procs::stderr(&o)
    );
}

const FORWARD: &str = "/proc/sys/net/ipv4/ip_forward";

/// One [`Net`] at a time in a test process: each turns IP forwarding on
/// and puts back what it found, which two at once would undo for the other.
static ONE_AT_A_TIME: Mutex<()> = Mutex::new(());

/// The hosts of one test; namespaces and links removed, IP forwarding
/// put back as it was, when dropped.
pub struct Net {
    names: Vec<String>,
    links: Vec<String>,
    forward: Option<String>,
    tag: u32,
    _one: MutexGuard<'static, ()>,
}

impl Drop for Net {
    fn drop(&mut self) {
        if let Some(f) = &self.forward {
            let _ = std::fs::write(FORWARD, f);
        }
        for n in &self.names {
            let _ = Command::new("ip").args(["netns", "del", n]).status();
        }
        for l in &self.links {
            // Gone with its namespace's end, mostly.
            let _ = Command::new("ip")
                .args(["link", "del", l])
                .stderr(Stdio::null())
                .status();
        }
    }
}

/// A host: its namespace, the test's end of its link, and its address.
#[derive(Clone, Debug)]
pub struct Host {
    pub ns: String,
    pub link: String,
    pub ip: String,
}

impl Default for Net {
    fn default() -> Net {
        Net::new()
    }
}

impl Net {
    pub fn new() -> Net {
        let one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
        let net = Net {
            names: Vec::new(),
            links: Vec::new(),
            forward: std::fs::read_to_string(FORWARD).ok(),
            tag: std::process::id() % 100_000,
            _one: one,
        };
        std::fs::write(FORWARD, "1").expect("IP forwarding on (this test needs root)");
        net
    }

    /// Host `i` (1..=250) on 10.79.i.0/24, its link held to `rate` each
    /// way by tc's token bucket if given (e.g. "200mbit").
    pub fn host(&mut self, i: u8, rate: Option<&str>) -> Host {
        let (ns, link) = (
            format!("sppm-t{}-{i}", self.tag),
            format!("st{}v{i}", self.tag),
        );
        let (here, there) = (format!("10.79.{i}.1"), format!("10.79.{i}.2"));
        run("ip", &["netns", "add", &ns]);
        self.names.push(ns.clone());
        run(
            "ip",
            &[
                "link", "add", &link, "type", "veth", "peer", "name", "eth0", "netns", &ns,
            ],
        );
        self.links.push(link.clone());
        run("ip", &["addr", "add", &format!("{here}/24"), "dev", &link]);
        run("ip", &["link", "set", &link, "up"]);
        let host = Host {
            ns,
            link,
            ip: there.clone(),
        };
        host.ip_in(&["addr", "add", &format!("{there}/24"), "dev", "eth0"]);
        host.ip_in(&["link", "set", "eth0", "up"]);
        host.ip_in(&["link", "set", "lo", "up"]);
        host.ip_in(&["route", "add", "default", "via", &here]);
        if let Some(rate) = rate {
            let tbf = [
                "root", "tbf", "rate", rate, "burst", "256kb", "latency", "50ms",
            ];
            run(
                "tc",
                &[&["qdisc", "add", "dev", &host.link][..], &tbf].concat(),
            );
            host.run_in("tc", &[&["qdisc", "add", "dev", "eth0"][..], &tbf].concat());
        }
        host
    }
}

/// The nftables table that holds a host's faults.
const TABLE: &str = "sppm_chaos";

impl Host {
    /// Runs `tool ARGS` inside the host's namespace.
    pub fn run_in(&self, tool: &str, args: &[&str]) {
        run(
            "ip",
            &[&["netns", "exec", &self.ns, tool][..], args].concat(),
        );
    }

    fn ip_in(&self, args: &[&str]) {
        self.run_in("ip", args);
    }

    /// Drops `percent` of the packets the host receives and of those it
    /// sends, at random (replacing any fault before).
    pub fn lose(&self, percent: u32) {
        assert!(percent <= 100);
        let rule = if percent == 100 {
            "drop".to_string()
        } else {
            format!("numgen random mod 100 < {percent} drop")
        };
        self.heal();
        let rules = format!(
            "table inet {TABLE} {{\n\
             chain in {{ type filter hook input priority 0; policy accept; {rule}; }}\n\
             chain out {{ type filter hook output priority 0; policy accept; {rule}; }}\n\
             }}\n"
        );
        let mut nft = Command::new("ip")
            .args(["netns", "exec", &self.ns, "nft", "-f", "-"])
            .stdin(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("nft (nftables is needed)");
        nft.stdin
            .take()
            .unwrap()
            .write_all(rules.as_bytes())
            .unwrap();
        let o = nft.wait_with_output().unwrap();
        assert!(o.status.success(), "nft: {}", procs::stderr(&o));
    }

    /// Cuts the host off: every packet in or out dropped, connections
    /// left open (nothing is reset), as a pulled cable or a dead switch.
    pub fn cut(&self) {
        self.lose(100);
    }

    /// Takes every fault of [`Host::lose`] or [`Host::cut`] away.
    pub fn heal(&self) {
        let _ = Command::new("ip")
            .args([
                "netns", "exec", &self.ns, "nft", "delete", "table", "inet", TABLE,
            ])
            .stderr(Stdio::null())
            .status();
    }

    /// `sppm-worker --listen IP:0 --threads 1` inside the host, with
    /// `token`; killed when dropped.
    pub fn worker(&self, token: &str) -> NsWorker {
        let bin = procs::bin_dir().join("sppm-worker");
        let mut child = Command::new("ip")
            .args(["netns", "exec", &self.ns])
            .arg(&bin)
            .args(["--listen", &format!("{}:0", self.ip), "--threads", "1"])
            .env("SPPM_TOKEN", token)
            .stdout(Stdio::piped())
            .spawn()
            .expect("start sppm-worker in its namespace");
        let mut line = String::new();
        std::io::BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        NsWorker {
            child,
            addr: line.trim().to_string(),
        }
    }
}

/// A worker inside a host; killed when dropped.
pub struct NsWorker {
    pub child: std::process::Child,
    pub addr: String,
}

impl Drop for NsWorker {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}
