//! Checkpoints across versions of the program: one written by the current
//! format version is stored in `tests/data`, so a change that breaks
//! reading it is seen (bump `VERSION` in `sppm/checkpoint.rs` and replace
//! the file in the same commit). Damaged checkpoints are refused by name.

use sppm_tests::procs;
use std::path::{Path, PathBuf};

/// The stored checkpoint: cornell-box, sppm, seed 3, 16 x 16, after 2 of
/// its iterations, on one worker.
fn stored() -> PathBuf {
    procs::repo().join("tests/data/cornell-16x16-it2.ckpt")
}

const RENDER: [&str; 8] = [
    "--integrator",
    "sppm",
    "--seed",
    "3",
    "--height",
    "16",
    "--workers",
    "1",
];

fn resume(out: &Path, ckpt: &Path, extra: &[&str]) -> std::process::Output {
    procs::sppm()
        .arg("render")
        .arg(procs::cornell())
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .args(RENDER)
        .arg("--resume")
        .arg(ckpt)
        .args(extra)
        .output()
        .unwrap()
}

/// Resumed from the stored file to 4 iterations, the image is the
/// uninterrupted 4-iteration render's, byte for byte.
#[test]
fn a_stored_checkpoint_keeps_loading() {
    let dir = procs::scratch("checkpoint-stored");
    let fresh = dir.join("fresh.exr");
    procs::render(
        &procs::cornell(),
        &fresh,
        &[&RENDER[..], &["--width", "16", "--iterations", "4"]].concat(),
    );
    // A copy: --resume does not write the file, but keep the stored one pristine.
    let ck = dir.join("stored.ckpt");
    std::fs::copy(stored(), &ck).unwrap();
    let out = dir.join("resumed.exr");
    let o = resume(&out, &ck, &["--width", "16", "--iterations", "4"]);
    let err = procs::stderr(&o);
    assert!(o.status.success(), "{err}");
    assert!(err.contains("at iteration 2 of 4"), "{err}");
    assert_eq!(
        std::fs::read(&out).unwrap(),
        std::fs::read(&fresh).unwrap(),
        "the stored checkpoint resumed to another image"
    );
}

/// Another format version, a truncated file and another render's size are
/// refused, each naming what is wrong; nothing is written.
#[test]
fn damaged_checkpoints_are_refused_by_name() {
    let dir = procs::scratch("checkpoint-damaged");
    let bytes = std::fs::read(stored()).unwrap();
    // After the 8-byte magic, the version (bincode varint: one byte).
    let mut other_version = bytes.clone();
    other_version[8] = 9;
    let cases: [(&str, Vec<u8>, &[&str], &str); 3] = [
        (
            "version",
            other_version,
            &["--width", "16"],
            "format version 9",
        ),
        (
            "truncated",
            bytes[..bytes.len() / 2].to_vec(),
            &["--width", "16"],
            "cannot read the checkpoint",
        ),
        ("size", bytes.clone(), &["--width", "17"], "--width"),
    ];
    for (name, content, extra, want) in cases {
        let ck = dir.join(format!("{name}.ckpt"));
        std::fs::write(&ck, content).unwrap();
        let out = dir.join(format!("{name}.exr"));
        let o = resume(&out, &ck, &[&["--iterations", "4"][..], extra].concat());
        let err = procs::stderr(&o);
        assert!(!o.status.success(), "{name}: resumed: {err}");
        assert!(
            err.contains(want) && err.contains(&*ck.to_string_lossy()),
            "{name}: {err}"
        );
        assert!(!out.exists(), "{name}: an image was written");
    }
}
