//! The fault rules hold for every integrator, not only SPPM's iteration:
//! a worker that dies in the middle of a pass of pt, pm or PPM costs
//! nothing but time. The worker is made to die (exit at once, without
//! answering) when a chosen call of that pass arrives (`--crash-on`, a
//! test flag), so the fault lands in the pass named, on any machine; the
//! image is the fault-free one, bit for bit, and the summary counts the
//! failure.

use sppm_tests::procs::{self, Worker};

/// pm as `tests/golden.rs` renders it, a little larger: 64 x 48, tiles
/// of 8 (48 tiles), 8,000 + 2,000 photons in batches of 500 (20 calls).
const PM: [&str; 20] = [
    "--integrator",
    "pm",
    "--spp",
    "2",
    "--global-photons",
    "8000",
    "--caustic-photons",
    "2000",
    "--photon-batch",
    "500",
    "--final-gather",
    "4",
    "--irradiance-cache",
    "0.3",
    "--tile-size",
    "8",
    "--seed",
    "4",
    "--width",
    "64",
];
const PT: [&str; 10] = [
    "--integrator",
    "pt",
    "--spp",
    "8",
    "--tile-size",
    "8",
    "--seed",
    "5",
    "--width",
    "64",
];
/// PPM: 6 iterations of 20,000 photons in batches of 1,000.
const PPM: [&str; 12] = [
    "--integrator",
    "ppm",
    "--iterations",
    "6",
    "--photons-per-iteration",
    "20000",
    "--photon-batch",
    "1000",
    "--seed",
    "3",
    "--width",
    "64",
];

/// Renders the Cornell box (height 48) with `flags` and `extra`; the
/// process's output.
fn render(out: &std::path::Path, flags: &[&str], extra: &[&str]) -> std::process::Output {
    procs::sppm()
        .arg("render")
        .arg(procs::cornell())
        .arg("--out")
        .arg(out)
        .args(["--quiet", "--height", "48"])
        .args(flags)
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn a_worker_dying_mid_pass_changes_nothing_for_pt_pm_and_ppm() {
    let dir = procs::scratch("integrator-faults");
    let cases: [(&str, &[&str], &str); 6] = [
        ("pt-tile", &PT, "RenderTile:5"),
        ("pm-photon-map", &PM, "TracePhotonMap:4"),
        ("pm-irradiance-cache", &PM, "IrradianceRecords:2"),
        ("pm-final-gather", &PM, "RenderTile:5"),
        ("ppm-photons", &PPM, "TracePhotons:30"),
        ("ppm-camera-pass", &PPM, "BeginIteration:3"),
    ];
    let mut references = std::collections::HashMap::new();
    for (name, flags, crash) in cases {
        let expected = references.entry(flags[1]).or_insert_with(|| {
            let out = dir.join(format!("{}-reference.exr", flags[1]));
            let o = render(&out, flags, &["--workers", "1"]);
            assert!(o.status.success(), "{}", procs::stderr(&o));
            std::fs::read(&out).unwrap()
        });
        let dying = Worker::start(&["--threads", "1", "--crash-on", crash]);
        let good = Worker::start(&["--threads", "1"]);
        let out = dir.join(format!("{name}.exr"));
        let o = render(
            &out,
            flags,
            &["--connect", &format!("{},{}", dying.addr, good.addr)],
        );
        let err = procs::stderr(&o);
        assert!(o.status.success(), "{name}: {err}");
        let stdout = String::from_utf8_lossy(&o.stdout);
        let counts = procs::worker_counts(&stdout, &dying.addr)
            .unwrap_or_else(|| panic!("{name}: no summary line for the dying worker: {stdout}"));
        assert!(
            counts.failed >= 1 && err.contains(&dying.addr),
            "{name}: the death was not counted or not named: {stdout}\n{err}"
        );
        assert!(
            std::fs::read(&out).unwrap() == *expected,
            "{name}: the image differs from the fault-free one"
        );
    }
}
