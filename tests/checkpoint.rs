//! Checkpoints across versions of the program: one written by the current
//! format version is stored in `tests/data`, so a change that breaks
//! reading it is seen (bump `VERSION` in `sppm/checkpoint.rs` and replace
//! the file in the same commit). Damaged checkpoints are refused by name.

use sppm_tests::checkpoint::first_region;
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

/// `bytes` with its checksum made again for what it now holds (as one who
/// edits a file on purpose would).
fn resealed(mut bytes: Vec<u8>) -> Vec<u8> {
    let body = bytes.len() - 32;
    let sum = blake3::hash(&bytes[..body]);
    bytes[body..].copy_from_slice(sum.as_bytes());
    bytes
}

/// `bytes` with the 3-byte vector length at `at` (256) replaced by 2^58.
fn huge_length(bytes: &[u8], at: usize) -> Vec<u8> {
    assert_eq!(bytes[at..at + 3], [0xFB, 0x00, 0x01]);
    let mut v = bytes[..at].to_vec();
    v.push(0xFD);
    v.extend_from_slice(&(1u64 << 58).to_le_bytes());
    v.extend_from_slice(&bytes[at + 3..]);
    resealed(v)
}

/// Another format version (an old file, or a damaged version number), a
/// truncated or edited file (its checksum), another render's size, a
/// region whose radius is NaN or whose flux is negative, and vectors whose
/// length says 2^58 (a panic, or an abort on 44 TB, before the decode had
/// a limit) are refused, each naming what is wrong; nothing is written.
#[test]
fn damaged_checkpoints_are_refused_by_name() {
    let dir = procs::scratch("checkpoint-damaged");
    let bytes = std::fs::read(stored()).unwrap();
    // After the 8-byte magic, the version (bincode varint: one byte).
    let mut other_version = bytes.clone();
    other_version[8] = 15;
    // Then the identity, whose first field is the numerics' version (one
    // byte): a build whose images differ, the file resealed as a whole.
    let numerics = sppm_proto::NUMERICS_VERSION as u8;
    assert_eq!(
        bytes[9], numerics,
        "the numerics' version after the format's"
    );
    let mut other_numerics = bytes.clone();
    other_numerics[9] = numerics + 1;
    let numerics_says = format!(
        "the numerics (version {} in the checkpoint, {numerics} now)",
        numerics + 1
    );
    let other_numerics = resealed(other_numerics);
    let region = first_region(&bytes);
    let mut nan_radius = bytes.clone();
    nan_radius[region + 8..region + 16].copy_from_slice(&f64::NAN.to_le_bytes());
    let mut negative_flux = bytes.clone();
    negative_flux[region + 16..region + 24].copy_from_slice(&(-1.0f64).to_le_bytes());
    // One flux value edited (halved), the checksum left as it was.
    let mut edited = bytes.clone();
    let tau: [u8; 8] = edited[region + 16..region + 24].try_into().unwrap();
    let half = f64::from_le_bytes(tau) * 0.5;
    edited[region + 16..region + 24].copy_from_slice(&half.to_le_bytes());
    assert_ne!(edited, bytes);
    // The file version 2 wrote (f32 batch sums merged in batch order, the
    // batch size in the identity): its body no longer decodes, and the
    // refusal names the version.
    let v2 = std::fs::read(procs::repo().join("tests/data/cornell-16x16-it2-v2.ckpt")).unwrap();
    // Version 3's (before PPM's strata joined the identity): its body
    // would decode as another identity, so the version refuses it first.
    let v3 = std::fs::read(procs::repo().join("tests/data/cornell-16x16-it2-v3.ckpt")).unwrap();
    // Version 4's (before the radii from footprints joined the identity).
    let v4 = std::fs::read(procs::repo().join("tests/data/cornell-16x16-it2-v4.ckpt")).unwrap();
    // Version 5's (before the photon sampler joined the identity).
    let v5 = std::fs::read(procs::repo().join("tests/data/cornell-16x16-it2-v5.ckpt")).unwrap();
    // Version 6's (before the camera sampler joined the identity).
    let v6 = std::fs::read(procs::repo().join("tests/data/cornell-16x16-it2-v6.ckpt")).unwrap();
    // Version 7's (before the specular paths joined the identity).
    let v7 = std::fs::read(procs::repo().join("tests/data/cornell-16x16-it2-v7.ckpt")).unwrap();
    // Version 8's (before the checksum).
    let v8 = std::fs::read(procs::repo().join("tests/data/cornell-16x16-it2-v8.ckpt")).unwrap();
    // Version 9's (the iteration's settings field by field in the identity).
    let v9 = std::fs::read(procs::repo().join("tests/data/cornell-16x16-it2-v9.ckpt")).unwrap();
    // Version 10's (before the numerics' version joined the identity).
    let v10 = std::fs::read(procs::repo().join("tests/data/cornell-16x16-it2-v10.ckpt")).unwrap();
    // Version 11's (before the error statistics kept sum d^4).
    let v11 = std::fs::read(procs::repo().join("tests/data/cornell-16x16-it2-v11.ckpt")).unwrap();
    // Version 12's (before the radius reduction's steps joined the identity).
    let v12 = std::fs::read(procs::repo().join("tests/data/cornell-16x16-it2-v12.ckpt")).unwrap();
    // Version 13's (before `--photon-sampler auto` and its probe).
    let v13 = std::fs::read(procs::repo().join("tests/data/cornell-16x16-it2-v13.ckpt")).unwrap();
    // The current format, numerics 3 (before the light's edge got the
    // specular paths' rays).
    let n3 = std::fs::read(procs::repo().join("tests/data/cornell-16x16-it2-n3.ckpt")).unwrap();
    // Numerics 4 (before more eye rays a pixel shared the light's and the
    // mirrors' chains with the specular paths).
    let n4 = std::fs::read(procs::repo().join("tests/data/cornell-16x16-it2-n4.ckpt")).unwrap();
    let cases: [(&str, Vec<u8>, &[&str], &str); 25] = [
        ("version 2", v2, &["--width", "16"], "format version 2"),
        ("version 3", v3, &["--width", "16"], "format version 3"),
        ("version 4", v4, &["--width", "16"], "format version 4"),
        ("version 5", v5, &["--width", "16"], "format version 5"),
        ("version 6", v6, &["--width", "16"], "format version 6"),
        ("version 7", v7, &["--width", "16"], "format version 7"),
        ("version 8", v8, &["--width", "16"], "format version 8"),
        ("version 9", v9, &["--width", "16"], "format version 9"),
        ("version 10", v10, &["--width", "16"], "format version 10"),
        ("version 11", v11, &["--width", "16"], "format version 11"),
        ("version 12", v12, &["--width", "16"], "format version 12"),
        ("version 13", v13, &["--width", "16"], "format version 13"),
        (
            "numerics 3",
            n3,
            &["--width", "16"],
            "the numerics (version 3 in the checkpoint, 5 now)",
        ),
        (
            "numerics 4",
            n4,
            &["--width", "16"],
            "the numerics (version 4 in the checkpoint, 5 now)",
        ),
        (
            "numerics",
            other_numerics,
            &["--width", "16"],
            &numerics_says,
        ),
        (
            "version",
            other_version,
            &["--width", "16"],
            "format version 15",
        ),
        (
            "truncated",
            bytes[..bytes.len() / 2].to_vec(),
            &["--width", "16"],
            "cannot read the checkpoint: its checksum does not match",
        ),
        (
            "edited",
            edited,
            &["--width", "16"],
            "its checksum does not match",
        ),
        (
            "huge regions",
            huge_length(&bytes, region - 3),
            &["--width", "16"],
            "holds 288230376151711744 regions for 256 pixels",
        ),
        (
            "huge direct light",
            huge_length(&bytes, region + 256 * 40),
            &["--width", "16"],
            "not a checkpoint of this program",
        ),
        ("size", bytes.clone(), &["--width", "17"], "--width"),
        (
            "radius steps",
            bytes.clone(),
            &["--width", "16", "--radius-photons", "128"],
            "--radius-photons (1 steps of the radius reduction an iteration in the checkpoint, 2 now)",
        ),
        (
            "photon depth",
            bytes.clone(),
            &["--width", "16", "--max-photon-depth", "2"],
            "--max-photon-depth (0 in the checkpoint, 2 now)",
        ),
        (
            "nan radius",
            resealed(nan_radius),
            &["--width", "16"],
            "non-finite or negative statistics",
        ),
        (
            "negative flux",
            resealed(negative_flux),
            &["--width", "16"],
            "non-finite or negative statistics",
        ),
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

/// PPM resumes too: every iteration, resumed or not, traces the visible
/// points of iteration 0, and the statistics it picks up carry on from
/// there. Checkpointed after 2 of 4 iterations (two
/// workers) and resumed to 4 (one worker), the image and its error bound
/// are the uninterrupted render's, byte for byte.
#[test]
fn ppm_resumes_to_the_uninterrupted_image() {
    let dir = procs::scratch("checkpoint-ppm");
    let common = [
        "--integrator",
        "ppm",
        "--width",
        "24",
        "--height",
        "24",
        "--seed",
        "5",
        "--photon-batch",
        "300",
    ];
    let fresh = dir.join("fresh.exr");
    procs::render(
        &procs::cornell(),
        &fresh,
        &[&common[..], &["--iterations", "4", "--workers", "2"]].concat(),
    );
    let ck = dir.join("ppm.ckpt");
    let ck_arg = ck.to_string_lossy().to_string();
    procs::render(
        &procs::cornell(),
        &dir.join("half.exr"),
        &[
            &common[..],
            &[
                "--iterations",
                "2",
                "--workers",
                "2",
                "--checkpoint",
                &ck_arg,
                "--checkpoint-every",
                "1",
            ],
        ]
        .concat(),
    );
    let out = dir.join("resumed.exr");
    let o = procs::sppm()
        .arg("render")
        .arg(procs::cornell())
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .args(common)
        .args(["--iterations", "4", "--workers", "1", "--resume", &ck_arg])
        .output()
        .unwrap();
    let err = procs::stderr(&o);
    // A run that ignored --resume would make the same image: it must say
    // where it picked up.
    assert!(
        o.status.success() && err.contains("at iteration 2 of 4"),
        "{err}"
    );
    let bytes = |p: &Path| std::fs::read(p).unwrap();
    assert_eq!(bytes(&out), bytes(&fresh), "ppm resumed to another image");
    let error = |p: &Path| {
        p.with_file_name(format!(
            "{}.error.exr",
            p.file_stem().unwrap().to_string_lossy()
        ))
    };
    assert_eq!(
        bytes(&error(&out)),
        bytes(&error(&fresh)),
        "ppm's error bound differs after the resume"
    );
    // Other strata are another render: refused, by the flag's name.
    let other = dir.join("other.exr");
    let o = procs::sppm()
        .arg("render")
        .arg(procs::cornell())
        .arg("--out")
        .arg(&other)
        .arg("--quiet")
        .args(common)
        .args([
            "--iterations",
            "4",
            "--ppm-samples",
            "9",
            "--resume",
            &ck_arg,
        ])
        .output()
        .unwrap();
    let err = procs::stderr(&o);
    assert!(
        !o.status.success() && err.contains("--ppm-samples (16 in the checkpoint, 9 now)"),
        "{err}"
    );
    assert!(!other.exists(), "an image was written");
}

/// `--resume` reads only a regular file no larger than the largest
/// render's checkpoint: a device would be read without end (`/dev/zero`),
/// and a file past that size is not read at all (a sparse 1 TiB one here,
/// which takes no disk).
#[test]
fn a_checkpoint_that_is_no_regular_file_or_too_large_is_not_read() {
    let dir = procs::scratch("checkpoint-not-a-file");
    let huge = dir.join("huge.ckpt");
    std::fs::File::create(&huge)
        .unwrap()
        .set_len(1 << 40)
        .unwrap();
    for (ck, want) in [
        (Path::new("/dev/zero"), "not a regular file"),
        (
            huge.as_path(),
            "1099511627776 bytes, more than a checkpoint",
        ),
    ] {
        let out = dir.join("x.exr");
        let o = resume(&out, ck, &["--iterations", "4"]);
        let err = procs::stderr(&o);
        assert!(
            !o.status.success() && err.contains(want) && err.contains(&*ck.to_string_lossy()),
            "{}: {err}",
            ck.display()
        );
        assert!(!out.exists(), "{}: an image was written", ck.display());
    }
}
