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
    procs::sppm()
        .arg("render")
        .arg(cornell())
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .args(SETTINGS)
        .args(extra)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap()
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
