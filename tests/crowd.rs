//! A crowd of idle connections does not lock a render out (issue 45,
//! class 6): 256 TCP connections that opened and sent nothing made a
//! worker refuse the coordinator ("hello failed: transport error") and a
//! listening coordinator refuse a joining worker. With 1,000 held open on
//! 127.0.0.1, a render through that worker and a join to that coordinator
//! succeed, with the bytes of a render no one crowded.

use sppm_tests::fault::{self, finish, reference};
use sppm_tests::procs::{self, Worker};
use std::net::TcpStream;
use std::time::{Duration, Instant};

/// Strangers: `n` connections to `addr` that send nothing, held open.
fn crowd(addr: &str, n: usize) -> Vec<TcpStream> {
    let addr = addr.trim_start_matches("http://");
    let started = Instant::now();
    let held: Vec<TcpStream> = (0..n)
        .map(|i| {
            TcpStream::connect_timeout(&addr.parse().unwrap(), Duration::from_secs(5))
                .unwrap_or_else(|e| panic!("connection {i} to {addr}: {e}"))
        })
        .collect();
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "the crowd took too long"
    );
    held
}

#[test]
fn a_thousand_idle_connections_lock_out_neither_worker_nor_coordinator() {
    let dir = procs::scratch("crowd");
    let expected = reference(&dir);

    let w = Worker::start(&["--token", "crowded"]);
    let strangers = crowd(&w.addr, 1000);
    let out = dir.join("through-a-crowded-worker.exr");
    finish(fault::start(
        &out,
        &["--connect", &w.addr, "--token", "crowded"],
    ));
    assert_eq!(std::fs::read(&out).unwrap(), expected, "other bytes");
    drop(strangers);

    let out = dir.join("joined-a-crowded-coordinator.exr");
    let mut coord = fault::start(
        &out,
        &[
            "--workers",
            "0",
            "--listen",
            "127.0.0.1:0",
            "--token",
            "crowded",
        ],
    );
    let (addr, _stderr) = fault::listening_addr(&mut coord);
    let strangers = crowd(&addr, 1000);
    let _joiner = Worker::start(&["--join", &addr, "--token", "crowded"]);
    finish(coord);
    assert_eq!(std::fs::read(&out).unwrap(), expected, "other bytes");
    drop(strangers);
}
