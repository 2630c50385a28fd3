//! The error bound's scale: at a confidence p, the bound must cover the
//! true error of a share p of pixels, and the window a test allows around
//! p comes from the binomial spread of the pixels counted, not from a
//! measurement of the code under test.
//!
//! A binomial spread needs independent trials. Neighbouring pixels are not
//! independent (their disks share photons: a region's radius starts at 4
//! pixel footprints), nor are a pixel's three channels (the same photons
//! and eye ray). So each render contributes only pixels on a lattice of
//! `STRIDE` pixels, farther apart than two initial radii, one channel
//! each, and the renders are independent seeds, each with the lattice
//! shifted so that together they sample the whole image. Pixels whose own
//! coverage probability differs from p make the count's variance smaller
//! than the binomial one (the sum of Bernoulli trials of unequal p_i has
//! variance sum p_i (1 - p_i) <= n p (1 - p)), so the window is, if
//! anything, wide.
//!
//! The truth is an independent renderer's image (Mitsuba 3) whose own noise
//! is allowed for per pixel: the bound widened in quadrature by the
//! reference's standard deviation times the same quantile.

use sppm_tests::image::Rgb;
use sppm_tests::procs;
use std::path::{Path, PathBuf};

/// Lattice spacing in pixels: more than twice the initial radius of 4
/// footprints, so no two counted pixels share a photon's deposit.
const STRIDE: usize = 9;

/// Half-width of the allowed window in binomial standard deviations: two
/// sided, a calibrated bound fails a check with probability 4.7e-4.
const WINDOW_SD: f64 = 3.5;

/// A scene, its reference at the render's resolution and the reference's
/// standard deviation per pixel and channel.
struct Truth {
    scene: PathBuf,
    width: usize,
    height: usize,
    reference: Rgb,
    sd: Vec<[f64; 3]>,
    /// The pixels compared, where not all.
    mask: Option<Vec<bool>>,
}

/// cornell-box at 128 x 128 against its Mitsuba reference averaged 2 x 2,
/// with the variance of that reference per pixel (`reference.variance.exr`,
/// estimated by `make_variance.py` with Mitsuba from 32 passes of its own;
/// a 2 x 2 block's mean has a quarter of its pixels' mean variance). Its
/// glass sphere focuses the light into a caustic on the floor, seen
/// directly and in the mirror sphere.
fn cornell() -> Truth {
    let dir = procs::repo().join("scenes/cornell-box");
    let reference = Rgb::read(&dir.join("reference.exr")).block_average(2);
    let sd = block_sd(&Rgb::read(&dir.join("reference.variance.exr")), 2);
    Truth {
        scene: procs::cornell(),
        width: 128,
        height: 128,
        reference,
        sd,
        mask: None,
    }
}

/// Standard deviations of the means of `k` x `k` blocks of independent
/// pixels of variance `var`.
fn block_sd(var: &Rgb, k: usize) -> Vec<[f64; 3]> {
    let n = (k * k) as f64;
    var.block_average(k)
        .data
        .iter()
        .map(|v| v.map(|x| (x.max(0.0) as f64 / n).sqrt()))
        .collect()
}

/// glossy-spheres at its own 128 x 96 against its Mitsuba reference, with
/// the per-pixel variance of that reference's mean (`reference.variance.exr`,
/// from the spread of its 16 passes). Only pixels its mask compares count
/// (the floor, and the spheres where n . v >= 0.5): at the silhouettes the
/// two renderers' masking-shadowing terms differ (README).
fn glossy_spheres() -> Truth {
    let dir = procs::repo().join("scenes/glossy-spheres");
    let reference = Rgb::read(&dir.join("reference.exr"));
    let sd = block_sd(&Rgb::read(&dir.join("reference.variance.exr")), 1);
    let mask = Rgb::read(&dir.join("reference.mask.exr"));
    Truth {
        scene: dir.join("scene.gltf"),
        width: 128,
        height: 96,
        reference,
        sd,
        mask: Some(mask.data.iter().map(|m| m[0] >= 1.0).collect()),
    }
}

/// The caustic scene at 128 x 128 against its reference averaged 2 x 2:
/// our own path tracer at 131,072 samples a pixel (not an independent
/// renderer; its README says so), with its per-pixel variance.
fn caustic() -> Truth {
    let dir = procs::repo().join("scenes/caustic");
    Truth {
        scene: dir.join("scene.gltf"),
        width: 128,
        height: 128,
        reference: Rgb::read(&dir.join("reference.exr")).block_average(2),
        sd: block_sd(&Rgb::read(&dir.join("reference.variance.exr")), 2),
        mask: None,
    }
}

/// A scene of issue 44 (door-ajar, two-rooms, sun-window) at 128 x 96 against its
/// Mitsuba reference (256 x 192, averaged 2 x 2), with that reference's
/// variance of the mean per pixel.
fn issue_44(name: &str) -> Truth {
    let dir = procs::repo().join("scenes").join(name);
    Truth {
        scene: dir.join("scene.gltf"),
        width: 128,
        height: 96,
        reference: Rgb::read(&dir.join("reference.exr")).block_average(2),
        sd: block_sd(&Rgb::read(&dir.join("reference.variance.exr")), 2),
        mask: None,
    }
}

/// The white furnace (albedo 0.8, Le 1) at 128 x 128: the truth is
/// analytic, Le / (1 - albedo) = 5 in every pixel and channel, with no
/// noise of its own. The camera at the box's centre sees only the back
/// wall, farther from its edges than a region's initial radius (4 pixel
/// footprints, 0.04 here), so the radiance field a disk takes in is
/// uniform: no kernel bias, only noise. Most photons land on the five
/// walls the camera does not see, which is what the chains seek to avoid.
fn furnace(dir: &Path) -> Truth {
    let (width, height) = (128, 128);
    let scene = sppm_tests::gltf::write(dir, "furnace.gltf", &sppm_tests::gltf::furnace(0.8, 1.0));
    Truth {
        scene,
        width,
        height,
        reference: Rgb {
            width,
            height,
            data: vec![[5.0; 3]; width * height],
        },
        sd: vec![[0.0; 3]; width * height],
        mask: None,
    }
}

/// Counted and covered lattice pixels of one render with seed `k`: the
/// lattice is shifted by k (mod `STRIDE`, in a different step along each
/// axis) and each pixel counts the channel (x + y + k) mod 3. Pixels the
/// reference sees as black in every channel (nothing there: no noise, no
/// bias) are not trials and are left out.
fn lattice_coverage(img: &Rgb, bound: &Rgb, t: &Truth, z: f64, k: usize) -> (u64, u64) {
    let (ox, oy) = (k % STRIDE, (k * 4 + k / STRIDE) % STRIDE);
    let (mut counted, mut covered) = (0, 0);
    for y in (oy..t.height).step_by(STRIDE) {
        for x in (ox..t.width).step_by(STRIDE) {
            let i = y * t.width + x;
            let r = t.reference.data[i];
            if r.iter().all(|&v| v == 0.0) || t.mask.as_ref().is_some_and(|m| !m[i]) {
                continue;
            }
            let c = (x + y + k) % 3;
            let e = (img.data[i][c] as f64 - r[c] as f64).abs();
            let b = bound.data[i][c] as f64;
            counted += 1;
            if (b * b + (z * t.sd[i][c]).powi(2)).sqrt() >= e {
                covered += 1;
            }
        }
    }
    (counted, covered)
}

/// The pooled coverage of `seeds` renders of `t` with `iterations` at each
/// confidence of `confidences` (confidence, its normal quantile z), and
/// the number of trials.
fn pooled_coverage(
    name: &str,
    t: &Truth,
    iterations: u32,
    seeds: usize,
    camera: &str,
    confidences: &[(&str, f64)],
) -> Vec<(f64, u64)> {
    pooled_coverage_with(
        name,
        t,
        (iterations, seeds),
        camera,
        "independent",
        confidences,
    )
}

/// [`pooled_coverage`] with the photons of `--photon-sampler sampler`.
fn pooled_coverage_with(
    name: &str,
    t: &Truth,
    (iterations, seeds): (u32, usize),
    camera: &str,
    sampler: &str,
    confidences: &[(&str, f64)],
) -> Vec<(f64, u64)> {
    let dir = procs::scratch(&coverage_dir(name, camera, sampler));
    let mut sums = vec![(0u64, 0u64); confidences.len()];
    for k in 0..seeds {
        for (j, &(confidence, z)) in confidences.iter().enumerate() {
            let out = dir.join(format!("{k}-{confidence}.exr"));
            procs::render(
                &t.scene,
                &out,
                &[
                    "--snapshot-every",
                    "0",
                    "--width",
                    &t.width.to_string(),
                    "--height",
                    &t.height.to_string(),
                    "--iterations",
                    &iterations.to_string(),
                    "--confidence",
                    confidence,
                    "--seed",
                    &(1000 + k).to_string(),
                    "--camera-sampler",
                    camera,
                    "--photon-sampler",
                    sampler,
                ],
            );
            let img = Rgb::read(&out);
            let bound = Rgb::read(&beside(&out, "error.exr"));
            let (n, inside) = lattice_coverage(&img, &bound, t, z, k);
            sums[j].0 += n;
            sums[j].1 += inside;
        }
    }
    sums.iter()
        .zip(confidences)
        .map(|(&(n, inside), &(confidence, _))| {
            let share = inside as f64 / n as f64;
            eprintln!(
                "{name}, {iterations} iterations, {camera} camera, {sampler} photons, confidence {confidence}: \
                 {inside} of {n} lattice pixels covered ({share:.4})"
            );
            (share, n)
        })
        .collect()
}

/// The scratch folder of [`pooled_coverage_with`]'s renders, named
/// `{k}-{confidence}.exr` for seed k.
fn coverage_dir(name: &str, camera: &str, sampler: &str) -> String {
    format!("coverage-{name}-{camera}-{sampler}")
}

fn beside(out: &Path, suffix: &str) -> PathBuf {
    let stem = out.file_stem().unwrap().to_string_lossy();
    out.with_file_name(format!("{stem}.{suffix}"))
}

/// The window a calibrated bound's coverage falls in: p +- `WINDOW_SD`
/// binomial standard deviations of `n` trials.
fn window(p: f64, n: u64) -> (f64, f64) {
    let sd = (p * (1.0 - p) / n as f64).sqrt();
    (p - WINDOW_SD * sd, p + WINDOW_SD * sd)
}

const CONFIDENCES: [(&str, f64); 2] = [("0.5", 0.6745), ("0.9", 1.6449)];

/// Renders `seeds` of `t` at 64 iterations with independent camera
/// samples and asserts each confidence's pooled coverage is inside its
/// binomial window.
fn check_two_sided(name: &str, t: &Truth, seeds: usize) {
    let got = pooled_coverage(name, t, 64, seeds, "independent", &CONFIDENCES);
    assert_in_windows(name, got);
}

/// Each of [`CONFIDENCES`]' pooled coverage inside its binomial window.
fn assert_in_windows(name: &str, got: Vec<(f64, u64)>) {
    for ((share, n), (confidence, _)) in got.into_iter().zip(CONFIDENCES) {
        let p: f64 = confidence.parse().unwrap();
        let (lo, hi) = window(p, n);
        assert!(
            (lo..=hi).contains(&share),
            "{name}: the bound at confidence {p} covers {share:.4} of {n} independent \
             pixels, outside the binomial window [{lo:.4}, {hi:.4}]"
        );
    }
}

/// cornell-box, 10 seeds, about 2,000 lattice pixels: windows of +-0.039
/// at 0.5 and +-0.023 at 0.9. Measured 0.511 and 0.907 (and 0.989 at
/// 0.99, inside its +-0.008; docs/error-estimation.md, section 5). Broken
/// on purpose, a bound whose noise term is 10% too small covers 0.473 at
/// 0.5 and 0.873 at 0.9, below that window's 0.877, and fails.
#[test]
fn the_bound_covers_its_confidence_on_cornell_box() {
    check_two_sided("cornell", &cornell(), 10);
}

/// The caustic scene (most of its light reaches the camera through the
/// glass sphere, seen directly and in the mirror), 10 seeds: measured
/// 0.507 and 0.881 (its window's lowest 0.876). At 0.99 the bound falls
/// short (0.977, below 0.982): the sharp caustic's kernel bias, which the
/// Laplacian estimate sees too little of (docs/error-estimation.md).
#[test]
fn the_bound_covers_its_confidence_on_the_caustic_scene() {
    check_two_sided("caustic", &caustic(), 10);
}

/// The white furnace with adaptive photon chains (issue 44): the bound
/// covers its confidence against the analytic answer, and the image mean
/// is that answer within the seeds' own spread. 5 seeds, 1,023 lattice
/// pixels: windows of +-0.055 at 0.5 and +-0.033 at 0.9. Measured (at
/// 0.5, 0.9, 0.99): adaptive 0.466, 0.894, 0.979; uniform photons 0.501,
/// 0.898, 0.986. Image means 5.0000 +- 0.0042 adaptive, 4.9997 +- 0.0044
/// uniform (standard errors of 5 seeds).
#[test]
fn the_bound_covers_its_confidence_in_a_white_furnace_with_adaptive_photons() {
    let t = furnace(&procs::scratch("coverage-furnace-scene"));
    let got = pooled_coverage_with(
        "furnace",
        &t,
        (64, 5),
        "independent",
        "adaptive",
        &CONFIDENCES,
    );
    assert_in_windows("furnace, adaptive photons", got);
    // The same renders' means (the confidence changes only the bound).
    let dir = procs::scratch_dir(&coverage_dir("furnace", "independent", "adaptive"));
    let means: Vec<f64> = (0..5)
        .map(|k| {
            let m = Rgb::read(&dir.join(format!("{k}-0.9.exr"))).channel_means();
            (m[0] + m[1] + m[2]) / 3.0
        })
        .collect();
    let n = means.len() as f64;
    let mean = means.iter().sum::<f64>() / n;
    let se = (means.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt();
    assert!(
        (mean - 5.0).abs() < 4.0 * se,
        "adaptive furnace: image mean {mean} of {means:?}, not 5 within 4 x {se}"
    );
    // The test can fail: 4 standard errors are well under 1% of the answer.
    assert!(4.0 * se < 0.05, "too noisy to test: se {se}");
}

/// With the camera samples from each pixel's Sobol sequences (the
/// default), a pixel's iterations are stratified, successive ones differ
/// more than independent ones would, and the noise estimate from their
/// differences overstates the noise of their mean (1.40-1.43x at 32
/// iterations, `the_noise_estimate_matches_the_spread_of_independent_renders`):
/// the bound is a looser one, so only the window's lower side holds it.
/// Measured on cornell-box, 6 seeds: 0.925 at 0.9 of 1,214 pixels (the
/// window's lower side 0.870).
#[test]
fn the_bound_covers_at_least_its_confidence_with_stratified_samples() {
    let got = pooled_coverage("cornell", &cornell(), 64, 6, "sobol", &CONFIDENCES[1..]);
    let (share, n) = got[0];
    let (lo, _) = window(0.9, n);
    assert!(
        share >= lo,
        "with Sobol camera samples the bound at 0.9 covers {share:.4} of {n} pixels, \
         below the binomial window's {lo:.4}"
    );
}

/// Prints the pooled coverage of any scene here, for measuring:
/// `COVERAGE=cornell|glossy-spheres|caustic|door-ajar|two-rooms|sun-window|furnace,ITERATIONS,SEEDS[,CAMERA[,PHOTONS]]`.
#[test]
#[ignore]
fn measure_coverage() {
    let spec = std::env::var("COVERAGE").unwrap_or_else(|_| "cornell,64,10".into());
    let f: Vec<&str> = spec.split(',').collect();
    let t = match f[0] {
        "cornell" => cornell(),
        "glossy-spheres" => glossy_spheres(),
        "caustic" => caustic(),
        "door-ajar" | "two-rooms" | "sun-window" => issue_44(f[0]),
        "furnace" => furnace(&procs::scratch("coverage-furnace-scene")),
        other => panic!("no scene {other}"),
    };
    let camera = f.get(3).copied().unwrap_or("independent");
    let sampler = f.get(4).copied().unwrap_or("independent");
    pooled_coverage_with(
        f[0],
        &t,
        (f[1].parse().unwrap(), f[2].parse().unwrap()),
        camera,
        sampler,
        &[("0.5", 0.6745), ("0.9", 1.6449), ("0.99", 2.5758)],
    );
}
