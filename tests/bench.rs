//! `sppm bench` through real processes, in its short mode: the scaling
//! benchmark's measured rows, the model built from them, and the accuracy benchmark's
//! table, slopes and plot against an analytic reference (the white
//! furnace: Le / (1 - albedo) everywhere).

use sppm_tests::gltf::{furnace, write};
use sppm_tests::procs;
use std::collections::HashMap;
use std::path::Path;

/// The CSV as rows of column name -> text.
fn read_csv(path: &Path) -> Vec<HashMap<String, String>> {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header: Vec<String> = lines.next().unwrap().split(',').map(String::from).collect();
    lines
        .map(|l| {
            header
                .iter()
                .cloned()
                .zip(l.split(',').map(String::from))
                .collect()
        })
        .collect()
}

fn num(row: &HashMap<String, String>, col: &str) -> f64 {
    row[col]
        .parse()
        .unwrap_or_else(|_| panic!("{col} = {:?}", row[col]))
}

/// The CI's short mode: 1 and 2 workers on a tiny image, without a tree
/// (`--fan-in 0`). Bytes are counted on the sockets: the radii go to every
/// worker (so the bytes sent grow with the count), one partial comes back
/// per worker (so the bytes received do not double).
#[test]
fn scaling_short_mode_measures_the_wire() {
    let (_, rows) = scaling(
        "bench-scaling",
        &[
            "--fan-in",
            "0",
            "--workers",
            "1,2",
            "--width",
            "48",
            "--height",
            "48",
            "--iterations",
            "4",
            "--photon-batch",
            "576",
        ],
    );
    let measured: Vec<_> = rows.iter().filter(|r| r["kind"] == "measured").collect();
    assert_eq!(measured.len(), 2, "{rows:?}");
    assert_eq!(num(measured[0], "efficiency"), 1.0);
    // 48 x 48 = 2304 photons in batches of 576: 4 jobs an iteration.
    assert!(measured.iter().all(|m| num(m, "jobs") == 4.0), "{rows:?}");
    assert!(
        measured
            .iter()
            .all(|m| num(m, "coordinator_cpu_seconds") > 0.0)
    );
    let (s1, s2) = (
        num(measured[0], "bytes_sent_per_iteration"),
        num(measured[1], "bytes_sent_per_iteration"),
    );
    let (r1, r2) = (
        num(measured[0], "bytes_received_per_iteration"),
        num(measured[1], "bytes_received_per_iteration"),
    );
    // The radii: 2304 f32 per worker and iteration, before compression.
    assert!(s1 > 1000.0 && s2 > 1.6 * s1, "sent {s1} and {s2}");
    // One partial per worker and iteration, whatever the batches: varints,
    // under 56 bytes a region, and the Ld of 2304 pixels,
    // plus the calls; two workers send two partials of half the photons
    // each, which touch fewer regions.
    assert!(
        r1 < 1.1 * (56.0 + 12.0) * 2304.0 + 10_000.0,
        "received {r1}"
    );
    assert!(r2 > r1 && r2 < 2.2 * r1, "received {r1} and {r2}");
    for m in &measured {
        let (cam, idle) = (num(m, "camera_share"), num(m, "idle_share"));
        assert!(
            cam > 0.0 && cam < 1.0 && (0.0..1.0).contains(&idle),
            "{m:?}"
        );
        assert!(num(m, "merge_seconds_per_iteration") > 0.0);
    }
}

/// `sppm bench scaling` on the cornell box with `args`, its CSV written
/// to a fresh `name` folder: standard output and the CSV's rows.
fn scaling(name: &str, args: &[&str]) -> (String, Vec<HashMap<String, String>>) {
    let dir = procs::scratch(name);
    let o = procs::sppm()
        .args(["bench", "scaling"])
        .arg(procs::cornell())
        .args(args)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", procs::stderr(&o));
    let rows = read_csv(&dir.join("scaling.csv"));
    (String::from_utf8_lossy(&o.stdout).into_owned(), rows)
}

/// Weak scaling: each worker brings the pixel count's photons to an
/// iteration (photons/s x seconds is the iteration's photons).
#[test]
fn scaling_weak_mode_gives_each_worker_its_photons() {
    let (_, rows) = scaling(
        "bench-weak",
        &[
            "--weak",
            "--workers",
            "1,2",
            "--width",
            "48",
            "--height",
            "48",
            "--iterations",
            "1",
            "--photon-batch",
            "576",
        ],
    );
    let measured: Vec<_> = rows.iter().filter(|r| r["kind"] == "measured").collect();
    for (m, want) in measured.iter().zip([2304.0, 4608.0]) {
        let photons = num(m, "photons_per_second") * num(m, "seconds_per_iteration");
        assert!((photons / want - 1.0).abs() < 0.01, "{photons} for {want}");
    }
    assert_eq!(measured.len(), 2);
}

/// The coordinator's load test: replay workers (a load generator, one
/// process) at weak scaling, so an iteration's photons and the partials
/// received grow with the workers; the table says what it is and how long
/// the coordinator spent decoding and checking.
#[test]
fn scaling_replay_mode_loads_the_coordinator_with_real_partials() {
    let (out, rows) = scaling(
        "bench-replay",
        &[
            "--replay",
            "--fan-in",
            "0",
            "--workers",
            "1,4",
            "--width",
            "48",
            "--height",
            "48",
            "--iterations",
            "2",
            "--photon-batch",
            "576",
        ],
    );
    assert!(
        out.contains("load generator") && out.contains("per worker"),
        "{out}"
    );
    let measured: Vec<_> = rows.iter().filter(|r| r["kind"] == "measured").collect();
    assert_eq!(measured.len(), 2, "{rows:?}");
    let (r1, r4) = (
        num(measured[0], "bytes_received_per_iteration"),
        num(measured[1], "bytes_received_per_iteration"),
    );
    // Four recorded partials against one, the same Ld in all.
    assert!(r4 > 2.5 * r1 && r4 < 4.2 * r1, "received {r1} and {r4}");
    assert!(measured.iter().all(|m| num(m, "check_seconds") > 0.0));
    // With fan-in 2 and two roots, two of the four relay the other two:
    // the coordinator takes two partials (each the sum of two, as many
    // regions as one).
    let (_, rows) = scaling(
        "bench-replay-tree",
        &[
            "--replay",
            "--coordinator-fan-in",
            "2",
            "--fan-in",
            "2",
            "--workers",
            "4",
            "--width",
            "48",
            "--height",
            "48",
            "--iterations",
            "2",
            "--photon-batch",
            "576",
        ],
    );
    let r4_tree = num(&rows[0], "bytes_received_per_iteration");
    assert!(
        r4_tree > 1.5 * r1 && r4_tree < 2.6 * r1,
        "received {r4_tree} through the tree, {r1} from one worker"
    );
    // A replay worker has no threads to choose.
    let o = procs::sppm()
        .args(["bench", "scaling", "--replay", "--threads", "2"])
        .arg(procs::cornell())
        .output()
        .unwrap();
    assert!(!o.status.success());
    assert!(
        procs::stderr(&o).contains("--threads"),
        "{}",
        procs::stderr(&o)
    );
}

/// `sppm bench model` from a short real run and a short load test: a row
/// per worker count with the term that limits it, one worker's efficiency
/// 1 and no count above it; a run that is not there is named.
#[test]
fn the_model_is_built_from_a_run_and_a_load_test() {
    let dir = procs::scratch("bench-model");
    let small = ["--width", "48", "--height", "48", "--iterations", "2"];
    let runs: [(&str, &[&str]); 2] = [
        ("run", &["--workers", "1", "--threads", "1"]),
        ("replay", &["--replay", "--workers", "1,4"]),
    ];
    for (sub, args) in runs {
        let o = procs::sppm()
            .args(["bench", "scaling"])
            .arg(procs::cornell())
            .args(args)
            .args(small)
            .arg("--out")
            .arg(dir.join(sub))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", procs::stderr(&o));
    }
    let model = |run: &str| {
        procs::sppm()
            .args(["bench", "model", "--run"])
            .arg(dir.join(run).join("scaling.csv"))
            .arg("--replay")
            .arg(dir.join("replay").join("scaling.csv"))
            .args([
                "--relay-ms",
                "6",
                "--encode-ms",
                "11",
                "--workers",
                "1,16,256",
            ])
            .arg("--out")
            .arg(dir.join("model"))
            .output()
            .unwrap()
    };
    let o = model("run");
    assert!(o.status.success(), "{}", procs::stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("(assumed)") && out.contains("terms:"), "{out}");
    let rows = read_csv(&dir.join("model").join("model.csv"));
    assert_eq!(rows.len(), 3, "{rows:?}");
    assert_eq!(num(&rows[0], "efficiency"), 1.0);
    assert!(
        rows.iter()
            .all(|r| num(r, "efficiency") <= 1.0 && !r["limit"].is_empty()),
        "{rows:?}"
    );
    assert!(num(&rows[2], "take") > num(&rows[0], "take"), "{rows:?}");
    let o = model("nothing");
    assert!(!o.status.success());
    assert!(
        procs::stderr(&o).contains("nothing"),
        "{}",
        procs::stderr(&o)
    );
}

/// A constant EXR: the furnace's analytic radiance.
fn constant_exr(path: &Path, w: usize, h: usize, v: f32) {
    exr::prelude::write_rgb_file(path, w, h, |_, _| (v, v, v)).unwrap();
}

#[test]
fn accuracy_short_mode_tables_fits_and_plots_every_integrator() {
    let dir = procs::scratch("bench-accuracy");
    let scene = write(&dir, "furnace.gltf", &furnace(0.8, 1.0));
    let reference = dir.join("five.exr");
    constant_exr(&reference, 24, 24, 5.0);
    let other = dir.join("other.csv");
    std::fs::write(
        &other,
        "integrator,seconds,relative_rmse\nelsewhere,0.5,0.3\nelsewhere,1.5,0.2\n",
    )
    .unwrap();
    let o = procs::sppm()
        .args(["bench", "accuracy"])
        .arg(&scene)
        .arg("--reference")
        .arg(&reference)
        .args([
            "--time-limit",
            "2.5",
            "--flags",
            "pm=--irradiance-cache 0.4 --global-photons 4000 --photon-batch 2000 --final-gather 16",
        ])
        .arg("--compare")
        .arg(&other)
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", procs::stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    let rows = read_csv(&dir.join("accuracy.csv"));
    for name in ["sppm", "ppm", "pm", "pt"] {
        let own: Vec<_> = rows.iter().filter(|r| r["integrator"] == name).collect();
        assert!(own.len() >= 2, "{name}: {own:?}\n{stdout}");
        let t: Vec<f64> = own.iter().map(|r| num(r, "seconds")).collect();
        assert!(t.windows(2).all(|w| w[1] > w[0]), "{name}: {t:?}");
        // The budget, give or take the last pass or iteration.
        assert!(
            *t.last().unwrap() >= 1.5 && *t.last().unwrap() < 5.0,
            "{name}: {t:?}"
        );
        // The furnace is 5.0 everywhere; every integrator gets there. Judged
        // by the work done, not by where the budget ends: a loaded machine
        // (CI runs this beside the binary's other tests) reaches fewer rows,
        // and the rows themselves are deterministic. The error must fall at
        // least as n^-1/4 in samples (SPPM's asymptotic rate is n^-1/3, the
        // unbiased pt and pm n^-1/2), over at least 3x the first row's work.
        let e: Vec<f64> = own.iter().map(|r| num(r, "relative_rmse")).collect();
        let n: Vec<f64> = own.iter().map(|r| num(r, "samples")).collect();
        let (n0, n1) = (n[0], *n.last().unwrap());
        assert!(n1 >= 3.0 * n0, "{name}: too little work to judge: {n:?}");
        let allowed = e[0] * (n0 / n1).powf(0.25);
        assert!(
            *e.last().unwrap() <= allowed,
            "{name}: {e:?} over {n:?}: the last above {allowed}"
        );
        // A bias would stay in the 8x8-block error, which averages the noise
        // away (0.02 for pm after 1 to 3 passes; a 5% bias fails here).
        let block = num(own.last().unwrap(), "relative_block_rmse");
        assert!(block < 0.05, "{name}: block error {block}");
        assert!(stdout.contains(&format!("{name}: slope")), "{stdout}");
    }
    // Log-spaced: each recorded SPPM iteration 2^(1/4) later than the one
    // before (the last, at the budget, may come sooner).
    let t: Vec<f64> = rows
        .iter()
        .filter(|r| r["integrator"] == "sppm")
        .map(|r| num(r, "seconds"))
        .collect();
    assert!(
        t[..t.len() - 1].windows(2).all(|w| w[1] >= 1.18 * w[0]),
        "{t:?}"
    );
    // The path tracer's error falls with its samples.
    let pt: Vec<f64> = rows
        .iter()
        .filter(|r| r["integrator"] == "pt")
        .map(|r| num(r, "rmse"))
        .collect();
    assert!(pt.last() < pt.first(), "{pt:?}");
    let png = std::fs::read(dir.join("accuracy.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    assert_eq!(u32::from_be_bytes(png[16..20].try_into().unwrap()), 960);
}

#[test]
fn accuracy_refuses_bad_flags_and_compare_files_by_name() {
    let dir = procs::scratch("bench-accuracy-bad");
    let scene = write(&dir, "furnace.gltf", &furnace(0.8, 1.0));
    let reference = dir.join("five.exr");
    constant_exr(&reference, 8, 8, 5.0);
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "integrator,seconds,relative_rmse\nx,1,lots\n").unwrap();
    let run = |extra: &[&str]| {
        procs::sppm()
            .args(["bench", "accuracy"])
            .arg(&scene)
            .arg("--reference")
            .arg(&reference)
            .args(["--time-limit", "0.2", "--integrators", "pt"])
            .args(extra)
            .output()
            .unwrap()
    };
    let o = run(&["--compare", bad.to_str().unwrap()]);
    let e = procs::stderr(&o);
    assert!(
        !o.status.success() && e.contains("bad.csv") && e.contains("line 2"),
        "{e}"
    );
    let o = run(&["--flags", "pt=--spp 0"]);
    let e = procs::stderr(&o);
    assert!(
        !o.status.success() && e.contains("--flags for pt") && e.contains("spp"),
        "{e}"
    );
    let o = run(&["--flags", "pt"]);
    assert!(
        procs::stderr(&o).contains("INTEGRATOR=FLAGS"),
        "{}",
        procs::stderr(&o)
    );
    let o = run(&["--exclude-above", "-1"]);
    assert!(!o.status.success());
}

/// `bench time-to-error` on the furnace (5.0 everywhere) rendered at twice
/// the reference's size: both counts reach the target, at the same
/// iteration (the same seed and photons give the same bits for any worker
/// count), the first count's speed-up is 1, and the files are written.
#[test]
fn time_to_error_short_mode_finds_the_same_iteration_for_every_count() {
    let dir = procs::scratch("bench-time-to-error");
    let scene = write(&dir, "furnace.gltf", &furnace(0.8, 1.0));
    let reference = dir.join("five.exr");
    constant_exr(&reference, 16, 16, 5.0);
    let o = procs::sppm()
        .args(["bench", "time-to-error"])
        .arg(&scene)
        .arg("--reference")
        .arg(&reference)
        .args(["--scale", "2", "--workers", "1,2", "--time-limit", "1.5"])
        .args(["--rounds", "1", "--error", "0.05"])
        .arg("--out")
        .arg(&dir)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}\n{stdout}", procs::stderr(&o));
    assert!(stdout.contains("32x32 (scored at 16x16"), "{stdout}");
    let rows = read_csv(&dir.join("time_to_error.csv"));
    assert_eq!(rows.len(), 2, "{rows:?}");
    assert_eq!(num(&rows[0], "speedup"), 1.0);
    let its: Vec<f64> = rows.iter().map(|r| num(r, "iterations_to_error")).collect();
    assert!(its[0] >= 1.0 && its[0] == its[1], "{its:?}");
    assert!(
        rows.iter().all(|r| num(r, "error_at_budget") <= 0.05),
        "{rows:?}"
    );
    let curves = read_csv(&dir.join("time_to_error_curves.csv"));
    assert!(
        curves
            .iter()
            .any(|r| r["integrator"] == "2 worker(s) round 0")
    );
    for png in ["time_to_error.png", "speedup.png"] {
        let bytes = std::fs::read(dir.join(png)).unwrap();
        assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{png}");
    }
    // A bad render flag is refused by name before anything is said,
    // started or written.
    let fresh = dir.join("not-made");
    let o = procs::sppm()
        .args(["bench", "time-to-error"])
        .arg(&scene)
        .arg("--reference")
        .arg(&reference)
        .args(["--workers", "1", "--flags", "--alpha 2"])
        .arg("--out")
        .arg(&fresh)
        .output()
        .unwrap();
    let err = procs::stderr(&o);
    assert!(!o.status.success(), "a bad render flag was taken");
    assert!(err.contains("--flags") && err.contains("--alpha"), "{err}");
    assert!(
        o.stdout.is_empty(),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(!fresh.exists());
}

/// `bench time-to-error --exclude-above V` scores without the pixels near
/// reference values above V: the furnace (5.0 everywhere) against a
/// reference with one pixel at 500 is far off with every pixel scored and
/// within 5% once that pixel and its 8 neighbours are left out.
#[test]
fn time_to_error_leaves_out_what_exclude_above_names() {
    let dir = procs::scratch("bench-time-to-error-exclude");
    let scene = write(&dir, "furnace.gltf", &furnace(0.8, 1.0));
    let reference = dir.join("hot.exr");
    exr::prelude::write_rgb_file(&reference, 16, 16, |x, y| {
        let v = if (x, y) == (8, 8) { 500.0 } else { 5.0 };
        (v, v, v)
    })
    .unwrap();
    let run = |exclude: &[&str], out: &str| {
        let o = procs::sppm()
            .args(["bench", "time-to-error"])
            .arg(&scene)
            .arg("--reference")
            .arg(&reference)
            .args(["--scale", "2", "--workers", "1", "--time-limit", "1.0"])
            .args(["--rounds", "1", "--error", "0.05"])
            .args(exclude)
            .arg("--out")
            .arg(dir.join(out))
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", procs::stderr(&o));
        let rows = read_csv(&dir.join(out).join("time_to_error.csv"));
        (num(&rows[0], "error_at_budget"), procs::stderr(&o))
    };
    let (all, _) = run(&[], "all");
    assert!(all > 0.5, "every pixel scored: {all}");
    let (kept, err) = run(&["--exclude-above", "100"], "kept");
    assert!(kept <= 0.05, "the hot pixel left out: {kept}");
    assert!(err.contains("leaving out 9 of 256 pixels"), "{err}");
}

/// bench scaling's iteration is the render's, so its `--flags` are render
/// flags, checked as `sppm render` checks them: a bad one is refused by
/// name, and a good one is taken (hyphens and all).
#[test]
fn scaling_takes_render_flags_and_refuses_bad_ones_by_name() {
    let small = ["--workers", "1", "--width", "32", "--height", "32"];
    let o = procs::sppm()
        .args(["bench", "scaling"])
        .arg(procs::cornell())
        .args(small)
        .args(["--iterations", "1", "--flags", "--specular-paths 0"])
        .output()
        .unwrap();
    let err = procs::stderr(&o);
    assert!(!o.status.success(), "a bad render flag was taken");
    assert!(
        err.contains("--flags") && err.contains("--specular-paths"),
        "{err}"
    );
    // Refused before anything is said or started: no table header.
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(!out.contains("photons/s"), "{out}");
    scaling(
        "bench-flags",
        &[
            &small[..],
            &["--iterations", "1", "--flags", "--specular-paths 1"],
        ]
        .concat(),
    );
}
