//! End to end: the real `sppm` coordinator with real `sppm-worker`
//! processes over gRPC on loopback.

use sppm_tests::image::{Rgb, rmse};
use sppm_tests::procs::{self, Worker};
use std::path::Path;

fn cornell() -> std::path::PathBuf {
    procs::repo().join("scenes/cornell-box/scene.gltf")
}

fn render(out: &Path, args: &[&str]) {
    let o = procs::sppm()
        .arg("render")
        .arg(cornell())
        .arg("--out")
        .arg(out)
        .args(["--quiet", "--integrator", "pt"])
        .args(args)
        .output()
        .unwrap();
    assert!(o.status.success(), "sppm failed: {}", procs::stderr(&o));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(stdout.contains("samples/s"), "no summary line: {stdout}");
}

/// The image of two hand-started workers (`--connect`) equals the image
/// of one spawned worker, bit for bit, and so does that of two spawned
/// workers with small tiles (other assignments of tiles to workers).
#[test]
fn two_workers_give_the_one_worker_image_bit_for_bit() {
    let dir = procs::scratch("bit-identical");
    let common = [
        "--width", "48", "--height", "40", "--spp", "8", "--seed", "5",
    ];
    let one = dir.join("one.exr");
    render(&one, &[&common[..], &["--workers", "1"]].concat());
    let (a, b) = (
        Worker::start(&["--threads", "1"]),
        Worker::start(&["--threads", "2"]),
    );
    let two = dir.join("two.exr");
    let connect = format!("{},{}", a.addr, b.addr);
    render(&two, &[&common[..], &["--connect", &connect]].concat());
    let spawned = dir.join("spawned.exr");
    render(
        &spawned,
        &[&common[..], &["--workers", "2", "--tile-size", "7"]].concat(),
    );
    let bytes = |p: &Path| std::fs::read(p).unwrap();
    assert_eq!(
        bytes(&one),
        bytes(&two),
        "--connect with two workers differs from one worker"
    );
    assert_eq!(
        bytes(&one),
        bytes(&spawned),
        "two spawned workers differ from one worker"
    );
    assert!(
        dir.join("one.png").exists(),
        "no PNG preview beside the EXR"
    );
    // The image is not trivially equal: it has light in it.
    let img = Rgb::read(&one);
    assert!(img.channel_means()[0] > 0.1);
}

/// The path tracer against Mitsuba 3's reference at 256 x 256: two
/// independent renders of 128 spp (seeds 1 and 2) measure our own noise.
///
/// - Per-channel means within 4 standard errors of their difference: ours
///   measured from the two renders (per pixel, the variance of the mean of
///   two is (a - b)^2 / 4; the image mean's is their sum over N^2), the
///   reference's from its README (2.43e-5 for the mean of all channels,
///   used for each). Those 4 standard errors must be under 0.5% of the
///   mean, so the test can fail; the 1% it asked before was about ten of
///   them.
/// - RMSE of 8 x 8 block averages below 1.25 x the RMSE that the two
///   images' noise alone would give: sqrt(ours^2 + reference^2), ours
///   measured as RMSE(A, B) / 2 of the block averages, the reference's
///   from its README (0.001495 at 4 x 4 blocks, so 0.00075 at 8 x 8).
///   With 3072 block values the RMSE itself varies by a few percent, so
///   25% is room for the heavy-tailed caustic pixels, not for a bias.
#[test]
fn cornell_box_matches_the_mitsuba_reference() {
    let dir = procs::scratch("cornell");
    let (a, b) = (dir.join("a.exr"), dir.join("b.exr"));
    let common = [
        "--width",
        "256",
        "--height",
        "256",
        "--spp",
        "128",
        "--workers",
        "2",
    ];
    render(&a, &[&common[..], &["--seed", "1"]].concat());
    render(&b, &[&common[..], &["--seed", "2"]].concat());
    let (a, b) = (Rgb::read(&a), Rgb::read(&b));
    let ours = a.average(&b);
    let reference = Rgb::read(&procs::repo().join("scenes/cornell-box/reference.exr"));
    let (m, r) = (ours.channel_means(), reference.channel_means());
    let n = a.data.len() as f64;
    for c in 0..3 {
        let var_sum: f64 = a
            .data
            .iter()
            .zip(&b.data)
            .map(|(p, q)| (p[c] as f64 - q[c] as f64).powi(2) / 4.0)
            .sum();
        let se = (var_sum.sqrt() / n).hypot(2.43e-5);
        let rel = (m[c] - r[c]) / r[c];
        eprintln!(
            "channel {c}: ours {:.6}, reference {:.6}, relative {:+.4}% (se {:.4}%)",
            m[c],
            r[c],
            rel * 100.0,
            se / r[c] * 100.0
        );
        assert!(
            (m[c] - r[c]).abs() < 4.0 * se,
            "channel {c} mean {} vs reference {} ({:+.3}%, se {se})",
            m[c],
            r[c],
            rel * 100.0
        );
        assert!(
            4.0 * se < 0.005 * r[c],
            "channel {c}: too noisy to test: se {se}"
        );
    }
    let own_block_noise = rmse(&a.block_average(8), &b.block_average(8)) / 2.0;
    let ref_block_noise: f64 = 0.001495 / 2.0;
    let expected = (own_block_noise.powi(2) + ref_block_noise.powi(2)).sqrt();
    let block = rmse(&ours.block_average(8), &reference.block_average(8));
    eprintln!(
        "8x8 block RMSE {block:.6}; noise alone {expected:.6} (ours {own_block_noise:.6}, reference {ref_block_noise:.6}); pixel RMSE {:.6}",
        rmse(&ours, &reference)
    );
    assert!(
        block < 1.25 * expected,
        "8x8 block RMSE {block} exceeds 1.25 x {expected}"
    );
}

fn children_of(pid: u32) -> Vec<u32> {
    let mut out = Vec::new();
    if let Ok(tasks) = std::fs::read_dir(format!("/proc/{pid}/task")) {
        for t in tasks.flatten() {
            if let Ok(s) = std::fs::read_to_string(t.path().join("children")) {
                out.extend(s.split_whitespace().filter_map(|p| p.parse::<u32>().ok()));
            }
        }
    }
    out
}

fn alive(pid: u32) -> bool {
    match std::fs::read_to_string(format!("/proc/{pid}/stat")) {
        Ok(s) => !s
            .rsplit(')')
            .next()
            .unwrap_or("")
            .trim_start()
            .starts_with('Z'),
        Err(_) => false,
    }
}

/// Local workers never outlive the coordinator, even when it is killed
/// with SIGKILL in the middle of a render.
#[test]
fn spawned_workers_exit_when_the_coordinator_is_killed() {
    let dir = procs::scratch("orphans");
    let mut coord = procs::sppm()
        .arg("render")
        .arg(cornell())
        .arg("--out")
        .arg(dir.join("x.exr"))
        .args([
            "--quiet",
            "--integrator",
            "pt",
            "--width",
            "256",
            "--spp",
            "100000",
            "--workers",
            "2",
        ])
        .spawn()
        .unwrap();
    let mut workers = Vec::new();
    for _ in 0..200 {
        workers = children_of(coord.id());
        if workers.len() == 2 {
            break;
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    assert_eq!(
        workers.len(),
        2,
        "the coordinator did not spawn two workers"
    );
    std::thread::sleep(std::time::Duration::from_millis(500));
    coord.kill().unwrap(); // SIGKILL: no destructor runs
    coord.wait().unwrap();
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(10);
    while workers.iter().any(|&w| alive(w)) && std::time::Instant::now() < deadline {
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    assert!(
        workers.iter().all(|&w| !alive(w)),
        "workers {workers:?} outlived the coordinator"
    );
}

/// A regression check, not an independent one: the caustic scene's
/// reference is our own path tracer (131,072 spp, seeds 1 to 8; see its
/// README), so this shows that the path tracer still renders what it did,
/// within noise. Two fresh seeds (101, 102) at 32 x 32 and 4096 spp,
/// their mean against the reference averaged over 8 x 8 pixels. Measured
/// on main at 944e092 with seeds 201 to 208:
///
/// - one render's image mean varies by 0.87% between seeds (the caustic,
///   found only through the sphere); the 8 renders' mean was 0.10% under
///   the reference's. Asked: the mean of two within 4 of its standard
///   errors (0.62% each), 2.5%.
/// - the mean absolute error per pixel and channel of two renders' mean:
///   0.0102 on average over 8 pairs, standard deviation 0.0003. Asked:
///   under 0.0102 + 4 x 0.0003. A caustic 10% too dim (some 5% of the
///   pixels at about 1) would add about 0.005.
#[test]
fn the_caustic_scene_still_renders_its_reference() {
    let dir = procs::scratch("caustic-regression");
    let scene = procs::repo().join("scenes/caustic/scene.gltf");
    let full = Rgb::read(&procs::repo().join("scenes/caustic/reference.exr"));
    let reference = full.block_average(8);
    let imgs: Vec<Rgb> = ["101", "102"]
        .iter()
        .map(|seed| {
            let out = dir.join(format!("c{seed}.exr"));
            procs::render(
                &scene,
                &out,
                &[
                    "--integrator",
                    "pt",
                    "--width",
                    "32",
                    "--height",
                    "32",
                    "--spp",
                    "4096",
                    "--tile-size",
                    "8",
                    "--seed",
                    seed,
                ],
            );
            Rgb::read(&out)
        })
        .collect();
    let pair = imgs[0].average(&imgs[1]);
    let mean = |img: &Rgb| img.channel_means().iter().sum::<f64>() / 3.0;
    let (m, want) = (mean(&pair), mean(&reference));
    let e = sppm_tests::image::mae(&pair, &reference);
    eprintln!(
        "caustic scene: mean {m:.5} vs reference {want:.5} ({:+.2}%), mean absolute error {e:.5}",
        (m / want - 1.0) * 100.0
    );
    assert!(
        (m - want).abs() < 4.0 * 0.0062 * want,
        "mean {m} vs reference {want}"
    );
    assert!(
        e < 0.0102 + 4.0 * 0.0003,
        "mean absolute error {e}, expected 0.0102 (sd 0.0003)"
    );
}

/// pt warns, by its scene file, where it cannot find some of the light:
/// sun-window's sun by way of its mirror. sppm, which traces it, does
/// not; nor does pt on cornell-box (an area light).
#[test]
fn pt_names_its_blind_spot_and_only_for_pt() {
    let dir = procs::scratch("pt-blind-spot");
    let sun = procs::repo().join("scenes/sun-window/scene.gltf");
    let small = ["--width", "16", "--height", "12"];
    let said = |scene: &Path, integrator: &[&str]| {
        let args: Vec<&str> = small.iter().chain(integrator).copied().collect();
        let out = dir.join(format!("{}.exr", args.join("")));
        let o = procs::render_output(scene, &out, &args);
        procs::stderr(&o)
    };
    let pt = said(&sun, &["--integrator", "pt", "--spp", "1"]);
    let warning = format!("warning: {}: pt cannot find the light", sun.display());
    assert!(pt.contains(&warning), "no blind-spot warning: {pt}");
    let sppm = said(&sun, &["--iterations", "1"]);
    assert!(!sppm.contains("pt cannot find"), "{sppm}");
    let box_pt = said(&cornell(), &["--integrator", "pt", "--spp", "1"]);
    assert!(!box_pt.contains("pt cannot find"), "{box_pt}");
}
