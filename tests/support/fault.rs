//! What the fault tests share: one small render (64 x 48, 60 iterations),
//! started as a child process, and its fault-free image to compare with.

use crate::procs;
use std::path::Path;
use std::process::{Child, Output};

pub const SETTINGS: [&str; 12] = [
    "--width",
    "64",
    "--height",
    "48",
    "--iterations",
    "60",
    "--photons-per-iteration",
    "20000",
    "--photon-batch",
    "1000",
    "--seed",
    "11",
];

pub fn cornell() -> std::path::PathBuf {
    procs::repo().join("scenes/cornell-box/scene.gltf")
}

pub fn start(out: &Path, extra: &[&str]) -> Child {
    start_with(out, &SETTINGS, extra)
}

/// `sppm render` of the Cornell box to `out` with `settings` and `extra`,
/// its standard output and error piped.
pub fn start_with(out: &Path, settings: &[&str], extra: &[&str]) -> Child {
    procs::sppm()
        .arg("render")
        .arg(cornell())
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .args(settings)
        .args(extra)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
}

/// The address a render started with `--listen` says it listens on; its
/// standard error is read on from here by a thread of its own, and
/// handed on through the receiver.
pub fn listening_addr(coord: &mut Child) -> (String, std::sync::mpsc::Receiver<String>) {
    use std::io::BufRead;
    let stderr = coord.stderr.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
        {
            let _ = tx.send(line);
        }
    });
    loop {
        let line = rx
            .recv_timeout(std::time::Duration::from_secs(30))
            .expect("the coordinator did not say where it listens");
        if let Some(a) = line.strip_prefix("sppm: listening for workers on ") {
            return (a.trim().to_string(), rx);
        }
    }
}

pub fn finish(child: Child) -> (Output, String) {
    let o = child.wait_with_output().unwrap();
    assert!(o.status.success(), "sppm failed: {}", procs::stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout).into_owned();
    (o, stdout)
}

/// The fault-free image, from one spawned worker.
pub fn reference(dir: &Path) -> Vec<u8> {
    let out = dir.join("reference.exr");
    finish(start(&out, &["--workers", "1"]));
    std::fs::read(out).unwrap()
}

pub fn signal(pid: u32, sig: &str) {
    let ok = std::process::Command::new("kill")
        .args([sig, &pid.to_string()])
        .status()
        .unwrap();
    assert!(ok.success(), "kill {sig} {pid}");
}
