//! Adaptive photon chains (`--photon-sampler adaptive`, issue 44) through
//! real processes: the image is the same bytes for any worker count, tree,
//! batch size and a worker killed mid-chain, and it is not the uniform
//! photons' image. `--photon-sampler auto` (the default) chooses them
//! where its probe of iteration 0 sees few photons, the same way for any
//! workers, fault and resume.

use sppm_tests::image::Rgb;
use sppm_tests::procs::{self, Worker};

fn two_rooms() -> std::path::PathBuf {
    procs::repo().join("scenes/two-rooms/scene.gltf")
}

/// 48 x 36 regions, chains of 1,000 photons, 5,500 photons an iteration
/// (the last chain 500).
const COMMON: [&str; 10] = [
    "--width",
    "48",
    "--height",
    "36",
    "--iterations",
    "3",
    "--photons-per-iteration",
    "5500",
    "--seed",
    "4",
];
/// The chains (`--chain-photons` is refused without them).
const ADAPTIVE: [&str; 4] = ["--photon-sampler", "adaptive", "--chain-photons", "1000"];

fn image(dir: &std::path::Path, name: &str, extra: &[&str]) -> Vec<u8> {
    let out = dir.join(format!("{name}.exr"));
    procs::render_output(&two_rooms(), &out, &[&COMMON[..], extra].concat());
    std::fs::read(&out).unwrap()
}

#[test]
fn adaptive_photons_give_the_same_bits_for_any_worker_count() {
    let dir = procs::scratch("adaptive-bits");
    // Photon jobs of 1,500 round up to 2,000 photons, two chains; of 300
    // to one chain.
    let adaptive = ADAPTIVE;
    let jobs = ["--photon-batch", "1500"];
    for integrator in ["sppm", "ppm"] {
        let i = ["--integrator", integrator, "--ppm-samples", "1"];
        let i = if integrator == "ppm" { &i[..] } else { &i[..2] };
        let one = image(
            &dir,
            &format!("{integrator}-1"),
            &[i, &adaptive, &jobs, &["--workers", "1"]].concat(),
        );
        for (name, extra) in [
            (
                "2-flat",
                &["--workers", "2", "--fan-in", "0", jobs[0], jobs[1]][..],
            ),
            (
                "4-tree-divided",
                &[
                    "--workers",
                    "4",
                    "--fan-in",
                    "2",
                    "--camera-pass",
                    "divided",
                    jobs[0],
                    jobs[1],
                ][..],
            ),
            (
                "small-jobs",
                &["--workers", "2", "--photon-batch", "300"][..],
            ),
        ] {
            let bytes = image(
                &dir,
                &format!("{integrator}-{name}"),
                &[i, &adaptive, extra].concat(),
            );
            assert!(bytes == one, "{integrator} {name}: not one worker's bytes");
        }
        let uniform = image(
            &dir,
            &format!("{integrator}-uniform"),
            &[i, &["--photon-sampler", "independent", "--workers", "1"]].concat(),
        );
        assert!(uniform != one, "{integrator}: the chains changed nothing");
    }
}

/// A worker killed while it traces a batch of chains (its second
/// TracePhotons; jobs of 300 photons round up to one chain): the batch is
/// traced again elsewhere, whole chains from their seeds, and the image
/// is the fault-free one.
#[test]
fn a_worker_killed_mid_chain_changes_nothing() {
    let dir = procs::scratch("adaptive-fault");
    let flags = [&ADAPTIVE[..], &["--photon-batch", "300"]].concat();
    let expected = image(
        &dir,
        "fault-free",
        &[&flags[..], &["--workers", "1"]].concat(),
    );
    let flags = [&COMMON[..], &flags].concat();
    let killed = with_a_worker_killed(&dir, &two_rooms(), &flags, "TracePhotons:2");
    assert!(
        killed == expected,
        "the image differs from the fault-free one"
    );
}

/// `scene` rendered with `flags` on two one-thread workers, the first
/// started with `--crash-on crash`: the image's bytes, once the summary
/// says that worker failed.
fn with_a_worker_killed(
    dir: &std::path::Path,
    scene: &std::path::Path,
    flags: &[&str],
    crash: &str,
) -> Vec<u8> {
    let lost = Worker::start(&["--threads", "1", "--crash-on", crash]);
    let rest = Worker::start(&["--threads", "1"]);
    let workers = format!("{},{}", lost.addr, rest.addr);
    let out = dir.join("killed.exr");
    let o = procs::render_output(scene, &out, &[flags, &["--connect", &workers]].concat());
    let stdout = String::from_utf8_lossy(&o.stdout);
    let killed =
        procs::worker_counts(&stdout, &lost.addr).expect("a summary line for the killed worker");
    assert!(killed.failed >= 1, "the worker was not lost: {stdout}");
    std::fs::read(&out).unwrap()
}

/// On cornell-box, where most photons are seen, the chains' image mean is
/// the uniform photons' within their measured noise: 6 seeds each, 64 x 64,
/// 16 iterations; the difference of the two means of seeds against the
/// standard error of that difference, from the seeds' spread.
#[test]
fn adaptive_photons_converge_to_the_uniform_mean_on_cornell_box() {
    let dir = procs::scratch("adaptive-mean");
    let mean_of = |sampler: &str, seed: u32| {
        let out = dir.join(format!("{sampler}-{seed}.exr"));
        let args = [
            "--width",
            "64",
            "--height",
            "64",
            "--iterations",
            "16",
            "--photon-sampler",
            sampler,
            "--seed",
            &seed.to_string(),
            "--workers",
            "1",
        ];
        procs::render_output(&procs::cornell(), &out, &args);
        let m = Rgb::read(&out).channel_means();
        (m[0] + m[1] + m[2]) / 3.0
    };
    let stats = |v: &[f64]| {
        let n = v.len() as f64;
        let mean = v.iter().sum::<f64>() / n;
        let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        (mean, var / n)
    };
    let seeds = 1..=6;
    let uniform: Vec<f64> = seeds.clone().map(|s| mean_of("independent", s)).collect();
    let adaptive: Vec<f64> = seeds.map(|s| mean_of("adaptive", s)).collect();
    let ((mu, vu), (ma, va)) = (stats(&uniform), stats(&adaptive));
    let se = (vu + va).sqrt();
    assert!(
        (mu - ma).abs() < 4.0 * se,
        "image means {mu} (uniform) and {ma} (adaptive), se {se}"
    );
    // The test can fail: the noise is a small share of the mean.
    assert!(4.0 * se < 0.01 * mu, "too noisy to test: se {se} of {mu}");
}

/// On scenes/sun-window, where about 1% of the uniform photons deposit
/// into a visible point, the chains at equal photons put the image nearer
/// the Mitsuba reference (averaged 2 x 2; its own noise, 0.8% of the mean
/// a pixel at full size, is negligible against these errors): 128 x 96, 32
/// iterations of the default 12,288 photons, chains of the default 4,096,
/// per-pixel RMSE over the reference's mean. Measured, seeds 1 to 8:
/// uniform 0.856-0.912, adaptive 0.459-0.521, ratios 1.72-1.98 (in 2.1x
/// the time: at equal photons, not equal time).
#[test]
fn where_few_photons_are_seen_the_chains_lower_the_error_at_equal_photons() {
    let dir = procs::scratch("adaptive-sun-window");
    let scene_dir = procs::repo().join("scenes/sun-window");
    let reference = Rgb::read(&scene_dir.join("reference.exr")).block_average(2);
    let mean = {
        let m = reference.channel_means();
        (m[0] + m[1] + m[2]) / 3.0
    };
    let error = |sampler: &str, seed: u32| {
        let out = dir.join(format!("{sampler}-{seed}.exr"));
        let seed = seed.to_string();
        let args = [
            "--width",
            "128",
            "--height",
            "96",
            "--iterations",
            "32",
            "--photon-sampler",
            sampler,
            "--seed",
            &seed,
        ];
        procs::render_output(&scene_dir.join("scene.gltf"), &out, &args);
        sppm_tests::image::rmse(&Rgb::read(&out), &reference) / mean
    };
    for seed in 1..=3 {
        let (u, a) = (error("independent", seed), error("adaptive", seed));
        eprintln!(
            "seed {seed}: relative RMSE uniform {u:.4}, adaptive {a:.4}, ratio {:.2}",
            u / a
        );
        assert!(u > 1.5 * a, "seed {seed}: uniform {u}, adaptive {a}");
    }
}

fn sun_window() -> std::path::PathBuf {
    procs::repo().join("scenes/sun-window/scene.gltf")
}

/// 48 x 36, 4 iterations of the default 1,728 photons in one job each.
const SMALL: [&str; 8] = [
    "--width",
    "48",
    "--height",
    "36",
    "--seed",
    "7",
    "--photon-batch",
    "2000",
];

/// `--photon-sampler auto` renders `scene` with `extra`: the image's bytes
/// and what it said on stderr.
fn auto(
    dir: &std::path::Path,
    scene: &std::path::Path,
    name: &str,
    extra: &[&str],
) -> (Vec<u8>, String) {
    let out = dir.join(format!("{name}.exr"));
    let o = procs::render_output(scene, &out, &[&SMALL[..], extra].concat());
    (std::fs::read(&out).unwrap(), procs::stderr(&o))
}

/// On sun-window, where about 1% of uniform photons are seen, the probe
/// of iteration 0 chooses the chains and says so; the image is the same
/// bytes for one worker, for two in a tree with the divided camera pass,
/// and with the worker the probe went to killed by it (the probe is its
/// first TracePhotons: every iteration's one job goes out with
/// BeginIteration). It is neither the uniform photons' image nor the
/// chains' from iteration 0 (iteration 0 is uniform). On cornell-box the
/// probe keeps uniform photons, and the image is theirs to the byte.
#[test]
fn auto_chooses_the_chains_where_few_photons_are_seen_the_same_for_any_workers() {
    let dir = procs::scratch("adaptive-auto");
    let four = ["--iterations", "4"];
    let (one, said) = auto(
        &dir,
        &sun_window(),
        "one",
        &[&four[..], &["--workers", "1"]].concat(),
    );
    assert!(
        said.contains("photon-sampler auto:")
            && said.contains(
                "reached a visible point (below 3.7%): adaptive photon chains from iteration 1"
            ),
        "{said}"
    );
    let tree = [
        "--workers",
        "2",
        "--fan-in",
        "2",
        "--camera-pass",
        "divided",
    ];
    let (two, _) = auto(&dir, &sun_window(), "two", &[&four[..], &tree].concat());
    assert!(two == one, "two workers in a tree: not one worker's bytes");
    let flags = [&SMALL[..], &four].concat();
    let killed = with_a_worker_killed(&dir, &sun_window(), &flags, "TracePhotons:1");
    assert!(
        killed == one,
        "a worker killed by the probe: not the fault-free bytes"
    );
    for sampler in ["independent", "adaptive"] {
        let flags = [&four[..], &["--workers", "1", "--photon-sampler", sampler]].concat();
        let (other, _) = auto(&dir, &sun_window(), sampler, &flags);
        assert!(other != one, "auto is {sampler}'s image");
    }
    let (cornell, said) = auto(&dir, &procs::cornell(), "cornell", &["--iterations", "2"]);
    assert!(said.contains("(not below 3.7%): uniform photons"), "{said}");
    let flags = ["--iterations", "2", "--photon-sampler", "independent"];
    let (independent, _) = auto(&dir, &procs::cornell(), "cornell-independent", &flags);
    assert!(
        cornell == independent,
        "cornell-box: auto is not the uniform photons' image"
    );
}

/// An auto render checkpointed after iteration 2 resumes with the
/// decision it made (the probe is not traced again: iteration 0's points
/// are long gone) to the uninterrupted image; a resume that asks for
/// another sampler is refused by name.
#[test]
fn auto_resumes_with_its_decision() {
    let dir = procs::scratch("adaptive-auto-resume");
    let (fresh, _) = auto(
        &dir,
        &sun_window(),
        "fresh",
        &["--iterations", "4", "--workers", "2"],
    );
    let ck = dir.join("auto.ckpt");
    let ck_arg = ck.to_string_lossy().to_string();
    let half = [
        "--iterations",
        "2",
        "--workers",
        "1",
        "--checkpoint",
        &ck_arg,
    ];
    auto(&dir, &sun_window(), "half", &half);
    let resume = ["--iterations", "4", "--workers", "1", "--resume", &ck_arg];
    let (resumed, said) = auto(&dir, &sun_window(), "resumed", &resume);
    assert!(said.contains("at iteration 2 of 4"), "{said}");
    assert!(
        !said.contains("photon-sampler auto:"),
        "probed again: {said}"
    );
    assert!(resumed == fresh, "resumed to another image");
    let out = dir.join("refused.exr");
    let o = procs::sppm()
        .arg("render")
        .arg(sun_window())
        .arg("--out")
        .arg(&out)
        .arg("--quiet")
        .args(SMALL)
        .args(resume)
        .args(["--photon-sampler", "independent"])
        .output()
        .unwrap();
    let err = procs::stderr(&o);
    assert!(
        !o.status.success()
            && err.contains(
                "--photon-sampler (auto, chains of 4096 photons in the checkpoint, not auto now)"
            ),
        "{err}"
    );
}
