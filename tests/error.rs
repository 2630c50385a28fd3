//! Progressive error estimation end to end: the automatic stop, and the
//! bias and noise estimates each against what they estimate (the bound's
//! coverage is `coverage.rs`'s).

use sppm_tests::gltf::write;
use sppm_tests::image::Rgb;
use sppm_tests::procs;
use std::path::{Path, PathBuf};

fn render(scene: &Path, out: &Path, args: &[&str]) -> String {
    procs::render(scene, out, &[&["--snapshot-every", "0"][..], args].concat())
}

fn cornell() -> PathBuf {
    procs::cornell()
}

fn beside(out: &Path, suffix: &str) -> PathBuf {
    let stem = out.file_stem().unwrap().to_string_lossy();
    out.with_file_name(format!("{stem}.{suffix}"))
}

/// The share of pixels whose error against the reference, relative as the
/// stop measures it (largest channel over largest channel, floored at 1% of
/// the mean), is within `target`, the reference's noise `sd` (per pixel and
/// channel) allowed for in quadrature at the same quantile `z`.
fn share_within(img: &Rgb, reference: &Rgb, sd: &[[f64; 3]], target: f64, z: f64) -> f64 {
    let all: Vec<f64> = img.data.iter().flatten().map(|&v| v as f64).collect();
    let lo = 0.01 * all.iter().sum::<f64>() / all.len() as f64;
    let ok = (0..img.data.len())
        .filter(|&i| {
            let l = img.data[i].iter().fold(0f32, |a, &b| a.max(b)) as f64;
            (0..3).all(|c| {
                let e = (img.data[i][c] as f64 - reference.data[i][c] as f64).abs();
                e <= ((target * l.max(lo)).powi(2) + (z * sd[i][c]).powi(2)).sqrt()
            })
        })
        .count();
    ok as f64 / img.data.len() as f64
}

/// `--target-error 0.1`: the render stops by itself, at the first
/// iteration that meets the target, and then the error against the reference is within 10%
/// for the share of pixels the stop promised (95%), less the 10% the
/// bound's confidence (0.9) allows to fall outside it. (10% takes 783
/// iterations, and 0.975 of the pixels were within it; before the noise
/// term took its degrees of freedom from each pixel's kurtosis, 302 and
/// 0.943: the pixels that decide the stop are the heavy-tailed ones.)
#[test]
fn the_render_stops_at_the_error_target() {
    let dir = procs::scratch("error-stop");
    let out = dir.join("stop.exr");
    let log = render(
        &cornell(),
        &out,
        &[
            "--width",
            "64",
            "--height",
            "64",
            "--iterations",
            "100000",
            "--target-error",
            "0.1",
        ],
    );
    eprintln!("{log}");
    assert!(log.contains("stopped at the error target"), "{log}");
    let iterations: u64 = log
        .split(", sppm, ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|s| s.parse().ok())
        .expect("iterations in the summary");
    // The stop is the first iteration that meets the target: the same
    // render (same seed, so the same bits) given one iteration fewer ends
    // at its limit without meeting it.
    let fewer = (iterations - 1).to_string();
    let before = render(
        &cornell(),
        &dir.join("before.exr"),
        &[
            "--width",
            "64",
            "--height",
            "64",
            "--iterations",
            &fewer,
            "--target-error",
            "0.1",
        ],
    );
    assert!(
        !before.contains("stopped at the error target")
            && before.contains(&format!(", sppm, {fewer} iterations")),
        "{before}"
    );
    let dir = procs::repo().join("scenes/cornell-box");
    let reference = Rgb::read(&dir.join("reference.exr")).block_average(4);
    // A 4 x 4 block's mean has a sixteenth of its pixels' mean variance.
    let sd: Vec<[f64; 3]> = Rgb::read(&dir.join("reference.variance.exr"))
        .block_average(4)
        .data
        .iter()
        .map(|v| v.map(|x| (x.max(0.0) as f64 / 16.0).sqrt()))
        .collect();
    let img = Rgb::read(&out);
    let share = share_within(&img, &reference, &sd, 0.1, 1.6449);
    eprintln!("after {iterations} iterations: {share:.3} of pixels within 10% of the reference");
    assert!(share >= 0.95 * 0.9, "{share}");
}

/// The noise estimate against the spread of independent renders: eight
/// seeds of the same render; per pixel channel the standard deviation of
/// the eight images, against the estimated standard error (the noise
/// image `OUT.se.exr`), compared on their means over the image.
/// Eight samples give a standard deviation to within about 25%; over 3072
/// pixel channels the means agree far closer. Measured on main at 3373de5
/// with seeds 0-7, 8-15, 16-23 and 24-31: the estimate is 0.965, 0.913,
/// 0.941 and 0.928 of the spread (mean 0.937, standard deviation 0.022):
/// it runs 6% low. Asked: between 0.85 and 1.03, the measured mean +- 4
/// standard deviations. These renders take independent camera samples;
/// with the default Sobol ones the estimate overstates the noise, as it
/// must where successive iterations are stratified against each other:
/// measured with numerics 5 (the light's edge averaged over 64 rays) at
/// seeds 0-7, 8-15, 16-23 and 24-31, the estimate is 1.185, 1.204, 1.210
/// and 1.193 of the spread (mean 1.198, standard deviation 0.011; with
/// numerics 4, its edge over the 8 specular paths, 1.404-1.434; with
/// numerics 3 it was 1.94 at seeds 0-7: the light's edge, stratified by
/// the Sobol samples and estimated as if it were not, had held much of
/// the overstatement). Asked: between 1.1 and 1.3 (4 standard
/// deviations, doubled), so never below the spread.
#[test]
fn the_noise_estimate_matches_the_spread_of_independent_renders() {
    let dir = procs::scratch("error-noise");
    let iterations = "32";
    for (camera, window) in [("independent", 0.85..=1.03), ("sobol", 1.1..=1.3)] {
        let ratio = noise_over_spread(&dir, iterations, camera);
        assert!(
            window.contains(&ratio),
            "{camera} camera: estimated noise over the spread {ratio} outside {window:?}"
        );
    }
}

/// The mean estimated noise of 8 renders of cornell-box over their spread
/// (32 x 32, seeds 0 to 7), the estimate from `OUT.se.exr`.
fn noise_over_spread(dir: &Path, iterations: &str, camera: &str) -> f64 {
    let mut imgs = Vec::new();
    let mut se = Vec::new();
    for seed in 0..8 {
        let out = dir.join(format!("n{seed}-{camera}.exr"));
        render(
            &cornell(),
            &out,
            &[
                "--width",
                "32",
                "--height",
                "32",
                "--iterations",
                iterations,
                "--seed",
                &seed.to_string(),
                "--camera-sampler",
                camera,
            ],
        );
        imgs.push(Rgb::read(&out));
        se.push(Rgb::read(&beside(&out, "se.exr")));
    }
    let n = imgs.len() as f64;
    let (mut spread, mut estimate, mut count) = (0.0, 0.0, 0.0);
    for i in 0..imgs[0].data.len() {
        for c in 0..3 {
            let v: Vec<f64> = imgs.iter().map(|im| im.data[i][c] as f64).collect();
            let mean = v.iter().sum::<f64>() / n;
            let sd = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            let est = se.iter().map(|s| s.data[i][c] as f64).sum::<f64>() / n;
            spread += sd;
            estimate += est;
            count += 1.0;
        }
    }
    // E[sd] of 8 normal samples is 0.965 sigma (c4).
    let (spread, estimate) = (spread / count / 0.9650, estimate / count);
    eprintln!(
        "noise, {camera} camera: spread of 8 seeds {spread:.5}, estimated {estimate:.5}, ratio {:.4}",
        estimate / spread
    );
    estimate / spread
}

/// A diffuse plane z = 0 (albedo `A`) under a point light at height 1 and
/// an ideal mirror at z = 2 facing it: the light the mirror sends down is
/// that of the light's image at height `H` = 3, so the photon-mapped part
/// of the radiance (the photons arrive after one specular bounce) is
/// L(rho) = A / pi * I H / (H^2 + rho^2)^(3/2), whose Laplacian is
/// A / pi * -3 I H (2 H^2 - 3 rho^2) / (H^2 + rho^2)^(7/2).
/// Photon paths stop after 2 bounces, so nothing else is density-estimated.
/// The camera at z = 1.5 looks straight down at rho <= 1.
const A: f64 = 0.5;
const I: f64 = 10.0;
const H: f64 = 3.0;

fn mirror_scene(dir: &Path) -> PathBuf {
    write(
        dir,
        "mirror.gltf",
        &sppm_tests::gltf::light_under_mirror(A as f32, I as f32),
    )
}

/// The bias estimate where the radiance's Laplacian is known: with a
/// radius held nearly fixed (alpha 0.999, R = 0.9 = 0.3 H), the bias
/// image in the middle of the view is 5/96 R^2 lap L (the kernel's
/// second-order bias), and the image's actual error there against the
/// exact answer is that bias too.
#[test]
fn the_bias_estimate_matches_a_known_laplacian() {
    let dir = procs::scratch("error-bias");
    let scene = mirror_scene(&dir);
    let out = dir.join("bias.exr");
    let (w, r) = (32usize, 0.9f64);
    render(
        &scene,
        &out,
        &[
            "--width",
            "32",
            "--height",
            "32",
            "--iterations",
            "64",
            "--photons-per-iteration",
            "262144",
            "--initial-radius",
            "0.9",
            "--alpha",
            "0.999",
            "--max-depth",
            "2",
        ],
    );
    let img = Rgb::read(&out);
    let bias = Rgb::read(&beside(&out, "bias.exr"));
    let noise = Rgb::read(&beside(&out, "noise.exr"));
    // Pixel (x, y) sees the plane at (u, v), u right, v up, over [-1, 1]^2.
    let at = |x: f64, y: f64| (2.0 * x / w as f64 - 1.0, 1.0 - 2.0 * y / w as f64);
    let lc = |rho2: f64| A / std::f64::consts::PI * I * H / (H * H + rho2).powf(1.5);
    let ld = |rho2: f64| A / std::f64::consts::PI * I * 1.0 / (1.0 + rho2).powf(1.5);
    let lap = |rho2: f64| {
        A / std::f64::consts::PI * -3.0 * I * H * (2.0 * H * H - 3.0 * rho2)
            / (H * H + rho2).powf(3.5)
    };
    // The exact mean of the kernel estimate: L convolved with the
    // normalised smooth kernel of radius R, by quadrature over the disk.
    let smoothed = |u: f64, v: f64| {
        let (mut s, mut wsum) = (0.0, 0.0);
        let n = 200;
        for i in 0..n {
            let t = (i as f64 + 0.5) / n as f64;
            let k = 1.0 - 10.0 * t.powi(3) + 15.0 * t.powi(4) - 6.0 * t.powi(5);
            for j in 0..64 {
                let phi = std::f64::consts::TAU * (j as f64 + 0.5) / 64.0;
                let (du, dv) = (r * t * phi.cos(), r * t * phi.sin());
                let wgt = k * t;
                s += wgt * lc((u + du).powi(2) + (v + dv).powi(2));
                wsum += wgt;
            }
        }
        s / wsum
    };
    let (mut est, mut want, mut err, mut exact, mut se2, mut n) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for y in 12..20 {
        for x in 12..20 {
            // The pixel's true radiance: a 4 x 4 average over its square.
            let (mut truth, mut lap_px, mut sm) = (0.0, 0.0, 0.0);
            for sy in 0..4 {
                for sx in 0..4 {
                    let (u, v) = at(
                        x as f64 + (sx as f64 + 0.5) / 4.0,
                        y as f64 + (sy as f64 + 0.5) / 4.0,
                    );
                    let rho2 = u * u + v * v;
                    truth += (ld(rho2) + lc(rho2)) / 16.0;
                    lap_px += lap(rho2) / 16.0;
                    sm += (smoothed(u, v) - lc(rho2)) / 16.0;
                }
            }
            est += bias.data[y * w + x][0] as f64;
            want += 5.0 / 96.0 * r * r * lap_px;
            err += img.data[y * w + x][0] as f64 - truth;
            exact += sm;
            se2 += (noise.data[y * w + x][0] as f64 / 1.6690).powi(2);
            n += 1.0;
        }
    }
    let (est, want, err, exact) = (est / n, want / n, err / n, exact / n);
    let se = (se2 / n).sqrt();
    eprintln!(
        "bias estimate {est:.5}, second-order bias {want:.5}, exact kernel bias {exact:.5}, actual error {err:.5} (one pixel's standard error {se:.5})"
    );
    // Measured on main at 3373de5 with seeds 0 to 5: the estimate is
    // 0.983 of the exact kernel bias, standard deviation 0.021 between
    // seeds (0.948 of the second-order term, which leaves out the higher
    // orders); the block's actual error is 0.935 of it, standard deviation
    // 0.066 (the block's noise: 64 pixels of standard error 0.002, a
    // little correlated). Asked: within 10% and 27% of the exact bias,
    // about 4 of those standard deviations, so that an estimate or an
    // error of zero (no bias) or of twice it fails.
    assert!(want < 0.0 && exact < 0.0);
    assert!(
        (est - exact).abs() < 0.10 * exact.abs(),
        "bias estimate {est} vs {exact} (second-order term {want})"
    );
    assert!(
        (err - exact).abs() < 0.27 * exact.abs(),
        "error {err} vs exact bias {exact}"
    );
}
