//! Every flag means what it says for the integrator it is given to
//! (issue 45, class 7): one that an integrator does not read is refused by
//! name (`--integrator pt --time-limit 2 --spp 100000` ran all 100,000
//! samples); `--time-limit` works for pt and pm too, in passes; and where
//! standard error is not a terminal, progress comes as lines.

use sppm_tests::procs;
use std::time::{Duration, Instant};

fn render(extra: &[&str], out: &std::path::Path) -> std::process::Output {
    procs::sppm()
        .arg("render")
        .arg(procs::cornell())
        .arg("--out")
        .arg(out)
        .args(["--width", "32", "--height", "32", "--workers", "1"])
        .args(extra)
        .output()
        .unwrap()
}

#[test]
fn a_flag_the_integrator_ignores_is_refused_by_name() {
    let dir = procs::scratch("flags-refused");
    let out = dir.join("x.exr");
    for (extra, says) in [
        (
            &["--integrator", "pt", "--photons-per-iteration", "5"][..],
            "--photons-per-iteration is for --integrator sppm and ppm, not pt",
        ),
        (
            &["--spp", "4"][..],
            "--spp is for --integrator pt and pm, not sppm",
        ),
        (
            &["--integrator", "pm", "--target-error", "0.1"][..],
            "--target-error is for --integrator sppm and ppm, not pm",
        ),
        (
            &["--integrator", "pm", "--photon-sampler", "adaptive"][..],
            "--photon-sampler is for --integrator sppm and ppm, not pm",
        ),
        (
            &["--integrator", "ppm", "--pm-k", "20"][..],
            "--pm-k is for --integrator pm, not ppm",
        ),
        (
            &["--integrator", "sppm", "--ppm-samples", "4"][..],
            "--ppm-samples is for --integrator ppm, not sppm",
        ),
        (
            &["--photon-sampler", "independent", "--chain-photons", "64"][..],
            "--chain-photons is for --photon-sampler adaptive and auto",
        ),
    ] {
        let o = render(&[extra, &["--quiet"]].concat(), &out);
        let err = procs::stderr(&o);
        assert!(!o.status.success(), "{extra:?} rendered");
        assert!(
            err.contains(says) && err.lines().count() == 1,
            "{extra:?}: {err}"
        );
        assert!(!out.exists(), "{extra:?}: an image was written");
    }
}

/// pt and pm stop at the time limit (here long before 100,000 samples a
/// pixel), in passes the summary counts; with standard error a pipe, a
/// progress line comes every --progress-every seconds.
#[test]
fn the_time_limit_holds_for_pt_and_pm_and_progress_comes_as_lines() {
    let dir = procs::scratch("flags-time");
    for integrator in ["pt", "pm"] {
        let out = dir.join(format!("{integrator}.exr"));
        let started = Instant::now();
        let o = render(
            &[
                "--integrator",
                integrator,
                "--time-limit",
                "3",
                "--spp",
                "100000",
                "--progress-every",
                "0.5",
            ],
            &out,
        );
        let took = started.elapsed();
        let (stdout, err) = (procs::stdout(&o), procs::stderr(&o));
        assert!(o.status.success(), "{integrator}: {err}");
        assert!(took < Duration::from_secs(30), "{integrator} took {took:?}");
        assert!(stdout.contains("passes ("), "{integrator}: {stdout}");
        let spp: u64 = stdout
            .split(&format!("{integrator}, "))
            .nth(1)
            .and_then(|s| s.split(" spp").next())
            .and_then(|s| s.parse().ok())
            .unwrap_or_else(|| panic!("{integrator}: no spp in {stdout}"));
        assert!((1..100_000).contains(&spp), "{integrator}: {spp} spp");
        assert!(
            err.contains("sppm: progress: "),
            "{integrator}: no progress line: {err}"
        );
        assert!(out.exists());
    }
}
