//! SPPM and PPM end to end: real coordinator, real workers.

use sppm_tests::gltf::{furnace, write};
use sppm_tests::image::{Rgb, mae, rmse};
use sppm_tests::procs;
use std::path::{Path, PathBuf};

fn render(scene: &Path, out: &Path, args: &[&str]) -> String {
    procs::render(scene, out, args)
}

fn cornell() -> PathBuf {
    procs::cornell()
}

/// Mean, smallest and largest value over every pixel and channel.
fn spread(img: &Rgb) -> (f64, f64, f64) {
    let v: Vec<f64> = img.data.iter().flatten().map(|&x| x as f64).collect();
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let lo = v.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = v.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    (mean, lo, hi)
}

/// The white furnace, Le = 1: SPPM's and PPM's image means against
/// Le / (1 - a) in every channel. The camera at the box's centre sees only
/// the back wall (|x|, |y| < 0.69), so a radius of 0.1 never reaches an
/// edge of the box, where a disk would take in the next wall's photons; the
/// radiance field is uniform, so the density estimate has no kernel bias
/// and what is left is noise.
///
/// Measured on main at 3373de5 with seeds 1 to 8 (6 and 14 for the first
/// case), one render's mean varies between seeds by:
/// - albedo 0.8, 48 iterations of 65,536 photons: 0.33% (sppm), 0.31%
///   (ppm), 0.34% (sppm with the disk kernel, seeds 1 to 6). Neither 4 x the photons nor 2 x the iterations brings it under
///   0.26%. Two seeds are averaged: 4 standard errors are 0.9%.
/// - albedo 0.99, 96 iterations of 4,096 photons: 0.14% (sppm), 0.19%
///   (ppm): 4 standard errors are 0.75% (the disk kernel, not measured
///   apart here, is held to the same).
///
/// Measured again at PPM's strata (seeds 1 to 8, both cases): the mean's
/// spread between seeds 0.32% and 0.19% with `--ppm-samples 1`, 0.12% and
/// 0.16% with 4 (pixels within [-5.1%, +5.6%] and
/// [-2.6%, +2.9%]); sppm 0.28% and 0.14%: the same tolerances hold.
///
/// Pixels: one render's pixels spread by 3.0-3.3% and 1.2-1.4%, over
/// [-8.6%, +15.7%] and [-5.4%, +4.7%] of the answer at the extremes of
/// 12 and 16 renders (the upper tail is the longer: a pixel's direct light
/// is one light sample an iteration). Asked: within 20% and 10%.
#[test]
fn white_furnace_sppm_and_ppm() {
    let dir = procs::scratch("sppm-furnace");
    for (albedo, photons, iterations, seeds, mean_tol, pixel_tol) in [
        (0.8f32, "65536", "48", &["21", "22"][..], 0.009, 0.2),
        (0.99, "4096", "96", &["21"][..], 0.0075, 0.1),
    ] {
        let scene = write(
            &dir,
            &format!("furnace-{albedo}.gltf"),
            &furnace(albedo, 1.0),
        );
        let expected = 1.0 / (1.0 - albedo as f64);
        for (integrator, kernel, samples) in [
            ("sppm", "smooth", None),
            ("ppm", "smooth", Some("1")),
            ("ppm", "smooth", Some("4")),
            ("sppm", "disk", None),
        ] {
            let mut means = [0f64; 3];
            let name = format!("{integrator} ({kernel}, ppm samples {samples:?})");
            let tag = samples.unwrap_or("default");
            let samples: Vec<&str> = samples
                .map(|k| vec!["--ppm-samples", k])
                .unwrap_or_default();
            for seed in seeds {
                let out = dir.join(format!("{integrator}-{kernel}-{albedo}-{seed}-{tag}.exr"));
                render(
                    &scene,
                    &out,
                    &[
                        &samples[..],
                        &[
                            "--integrator",
                            integrator,
                            "--kernel",
                            kernel,
                            "--width",
                            "16",
                            "--height",
                            "16",
                            "--iterations",
                            iterations,
                            "--photons-per-iteration",
                            photons,
                            "--initial-radius",
                            "0.1",
                            "--seed",
                            seed,
                        ],
                    ]
                    .concat(),
                );
                let img = Rgb::read(&out);
                let (_, lo, hi) = spread(&img);
                eprintln!(
                    "{name} albedo {albedo} seed {seed}: means {:?}, pixels in [{lo:.4}, {hi:.4}], expected {expected:.4}",
                    img.channel_means()
                );
                // Every pixel is a sound estimate: no NaN, nothing wildly off.
                assert!(
                    lo > (1.0 - pixel_tol) * expected && hi < (1.0 + pixel_tol) * expected,
                    "{name} albedo {albedo}: pixels in [{lo}, {hi}]"
                );
                for (m, c) in means.iter_mut().zip(img.channel_means()) {
                    *m += c / seeds.len() as f64;
                }
            }
            for (c, mean) in means.into_iter().enumerate() {
                assert!(
                    (mean - expected).abs() < mean_tol * expected,
                    "{name} albedo {albedo} channel {c}: mean {mean}, expected {expected}"
                );
            }
        }
    }
}

/// 10^4 iterations of 256 photons on a 16 x 16 furnace (albedo 0.8):
/// nothing turns NaN or Inf, the image mean is still within 1% of 5, and
/// every region's radius has shrunk as much as its photon count allows.
/// Read from the final checkpoint, a region of count N (alpha 0.7, R0^2 =
/// 0.01) lies between the two extremes of the schedule: all its photons in
/// one iteration (R^2 = alpha R0^2, the least shrinking) and in
/// infinitely many small ones after a first of one photon (the continuous
/// limit, R^2 = alpha R0^2 (N / alpha)^((alpha - 1) / alpha), the most: a
/// step of M photons shrinks ln R^2 by less than the integral of
/// (1 - 1/alpha) dN / N over its alpha M, by Bernoulli's inequality).
#[test]
fn ten_thousand_iterations_stay_stable() {
    let dir = procs::scratch("sppm-stability");
    let scene = write(&dir, "furnace.gltf", &furnace(0.8, 1.0));
    let out = dir.join("stable.exr");
    render(
        &scene,
        &out,
        &[
            "--width",
            "16",
            "--height",
            "16",
            "--iterations",
            "10000",
            "--photons-per-iteration",
            "256",
            "--initial-radius",
            "0.1",
            "--workers",
            "1",
            "--snapshot-every",
            "0",
            "--checkpoint",
            dir.join("stable.ckpt").to_str().unwrap(),
        ],
    );
    let regions = sppm_tests::checkpoint::regions(&std::fs::read(dir.join("stable.ckpt")).unwrap());
    let (alpha, r0_2) = (0.7f64, 0.01f64);
    let mut shrink = 0.0;
    for &(n, r2) in &regions {
        assert!(n > 0.0, "a region received no photon in 10^4 iterations");
        let most = alpha * r0_2 * (n / alpha).powf((alpha - 1.0) / alpha);
        assert!(
            r2 <= alpha * r0_2 * (1.0 + 1e-12) && r2 >= most * (1.0 - 1e-9),
            "a region of count N = {n} has R^2 = {r2}, outside [{most}, {}]",
            alpha * r0_2
        );
        shrink += r0_2 / r2 / regions.len() as f64;
    }
    eprintln!("the radii shrank {shrink:.1}-fold in area on average");
    let img = Rgb::read(&out);
    assert!(
        img.data.iter().flatten().all(|v| v.is_finite() && *v > 0.0),
        "a pixel is not finite and positive"
    );
    for (c, mean) in img.channel_means().into_iter().enumerate() {
        assert!(
            (mean - 5.0).abs() < 0.05,
            "channel {c}: mean {mean} after 10^4 iterations"
        );
    }
}

/// SPPM and PPM give the same EXR bytes with one, two and four workers
/// (small batches, so that they share every iteration's photons), with
/// independent photons and with Sobol photons, and with the camera samples
/// from each pixel's Sobol sequence (the default) and independent.
#[test]
fn one_and_two_workers_give_the_same_bits() {
    let dir = procs::scratch("sppm-bits");
    for (integrator, sampler, camera) in [
        ("sppm", "independent", "sobol"),
        ("ppm", "independent", "sobol"),
        ("sppm", "sobol", "sobol"),
        ("sppm", "independent", "independent"),
    ] {
        let sampler = &*format!("{sampler}-{camera}");
        let (photons, _) = sampler.split_once('-').unwrap();
        let common = [
            "--photon-sampler",
            photons,
            "--camera-sampler",
            camera,
            "--integrator",
            integrator,
            "--width",
            "48",
            "--height",
            "40",
            "--iterations",
            "4",
            "--photon-batch",
            "700",
            "--seed",
            "3",
        ];
        let one = dir.join(format!("{integrator}-{sampler}-one.exr"));
        let two = dir.join(format!("{integrator}-{sampler}-two.exr"));
        render(
            &cornell(),
            &one,
            &[&common[..], &["--workers", "1"]].concat(),
        );
        render(
            &cornell(),
            &two,
            &[&common[..], &["--workers", "2"]].concat(),
        );
        assert_eq!(
            std::fs::read(&one).unwrap(),
            std::fs::read(&two).unwrap(),
            "{integrator}: 1 and 2 workers differ"
        );
        // The error estimate too: its statistics merge like the rest.
        let error = |p: &Path| {
            std::fs::read(p.with_file_name(format!(
                "{}.error.exr",
                p.file_stem().unwrap().to_string_lossy()
            )))
            .unwrap()
        };
        assert_eq!(
            error(&one),
            error(&two),
            "{integrator}: error bounds differ"
        );
        let four = dir.join(format!("{integrator}-{sampler}-four.exr"));
        render(
            &cornell(),
            &four,
            &[&common[..], &["--workers", "4"]].concat(),
        );
        assert_eq!(
            std::fs::read(&one).unwrap(),
            std::fs::read(&four).unwrap(),
            "{integrator}: 1 and 4 workers differ"
        );
        assert!(Rgb::read(&one).channel_means()[0] > 0.1);
    }
    // The flag reaches the photons: the Sobol photons are other photons.
    let read = |name: &str| std::fs::read(dir.join(name)).unwrap();
    assert_ne!(
        read("sppm-independent-sobol-one.exr"),
        read("sppm-sobol-sobol-one.exr")
    );
    // And the camera's: the Sobol camera samples are other samples.
    assert_ne!(
        read("sppm-independent-sobol-one.exr"),
        read("sppm-independent-independent-one.exr")
    );
}

/// cornell-box against the Mitsuba reference at 256 x 256, 32 iterations,
/// with seeds 21 and 22 (the figures below were measured with seeds 31 to
/// 46, 16 renders, with the initial radius of 4 footprints, the camera
/// samples from each pixel's Sobol sequences and 8 eye rays along the
/// mirror and glass spheres (`--specular-paths 8`); with one ray there
/// the same seeds gave bias -0.027, -0.002, +0.002%, a spread of
/// 0.051-0.055% and a block error of 0.00109, sd 0.00004; with
/// independent camera samples too, +0.016, +0.046, +0.053%, 0.063-0.076%
/// and 0.00144, sd 0.00008).
///
/// - Per-channel means: one render's mean varies by 0.045, 0.048, 0.044%
///   between seeds (standard deviation of 16) and the mean of the 16 is off
///   the reference by -0.022, +0.003, +0.007% (SPPM's bias at 32
///   iterations, within 2 of its standard errors). The mean of two renders
///   must be within 4 standard errors of that measured bias (standard
///   errors: its own, the bias estimate's and the reference's, 2.43e-5):
///   about 0.17% either side of it, where the test asked 1.5% before.
/// - The mean absolute error of 8 x 8 block averages of the mean of two
///   renders: 0.00105 on average over 8 pairs of those seeds, standard
///   deviation 0.000036 (its RMSE varies between pairs, ruled by a few
///   firefly blocks, which is why the test does not use it). Asked under
///   0.00105 + 4 x 0.000036: a 5% error on a wall that
///   fills an eighth of the image adds about 0.0006. With independent
///   camera samples (0.00144) it fails.
/// - The block error falls from 2 to 8 to 32 iterations (seed 21).
#[test]
fn cornell_box_converges_to_the_reference() {
    let dir = procs::scratch("sppm-cornell");
    let reference = Rgb::read(&procs::repo().join("scenes/cornell-box/reference.exr"));
    let ref_block = reference.block_average(8);
    let run = |iterations: &str, seed: &str| {
        let out = dir.join(format!("it{iterations}-s{seed}.exr"));
        render(
            &cornell(),
            &out,
            &[
                "--width",
                "256",
                "--height",
                "256",
                "--iterations",
                iterations,
                "--seed",
                seed,
                "--snapshot-every",
                "0",
            ],
        );
        Rgb::read(&out)
    };
    let (mut errors, mut last) = (Vec::new(), None);
    for iterations in ["2", "8", "32"] {
        let img = run(iterations, "21");
        let e = mae(&img.block_average(8), &ref_block);
        eprintln!("{iterations} iterations: 8x8 block mean absolute error {e:.6}");
        errors.push(e);
        last = Some(img);
    }
    assert!(
        errors[0] > errors[1] && errors[1] > errors[2],
        "block errors do not fall: {errors:?}"
    );
    let pair = last.unwrap().average(&run("32", "22"));
    let (m, r) = (pair.channel_means(), reference.channel_means());
    let (sd, bias, bias_se) = (
        [0.00045, 0.00048, 0.00044],
        [-0.00022, 0.00003, 0.00007],
        [0.00011, 0.00012, 0.00011],
    );
    for c in 0..3 {
        let rel = (m[c] - r[c]) / r[c];
        let se = (sd[c] * sd[c] / 2.0 + bias_se[c] * bias_se[c] + (2.43e-5 / r[c]).powi(2)).sqrt();
        eprintln!(
            "channel {c}: mean {:.6} vs reference {:.6} ({:+.3}%, measured bias {:+.3}% +- {:.3}%)",
            m[c],
            r[c],
            rel * 100.0,
            bias[c] * 100.0,
            4.0 * se * 100.0
        );
        assert!(
            (rel - bias[c]).abs() < 4.0 * se,
            "channel {c}: mean {} vs reference {} ({:+.3}%, measured bias {:+.3}%, se {:.3}%)",
            m[c],
            r[c],
            rel * 100.0,
            bias[c] * 100.0,
            se * 100.0
        );
    }
    let block = mae(&pair.block_average(8), &ref_block);
    eprintln!("two seeds, 32 iterations: 8x8 block mean absolute error {block:.6}");
    assert!(
        block < 0.00105 + 4.0 * 0.000036,
        "8x8 block mean absolute error {block}, expected 0.00105 (sd 0.000036)"
    );
}

/// PPM converges: its eye rays stay iteration 0's, 4 strata a pixel
/// (`--ppm-samples 4`, 128 x 128 pixels, 256 x 256 regions), but its
/// direct light is traced anew every iteration, so the error against the
/// reference (8 x 8 blocks of pixels) falls from 2 to 8 to 32
/// iterations. PPM as it was before (one eye ray a pixel, its direct light
/// along it) kept its first iteration's error to four digits for 950
/// iterations (benches/HISTORY.md), so it fails this.
#[test]
fn ppm_converges_with_iterations() {
    let dir = procs::scratch("ppm-converges");
    let reference = Rgb::read(&procs::repo().join("scenes/cornell-box/reference.exr"));
    let ref_block = reference.block_average(16);
    let mut errors = Vec::new();
    for iterations in ["2", "8", "32"] {
        let out = dir.join(format!("it{iterations}.exr"));
        render(
            &cornell(),
            &out,
            &[
                "--integrator",
                "ppm",
                "--ppm-samples",
                "4",
                "--width",
                "128",
                "--height",
                "128",
                "--iterations",
                iterations,
                "--seed",
                "21",
                "--snapshot-every",
                "0",
            ],
        );
        let img = Rgb::read(&out);
        assert_eq!(
            (img.width, img.height),
            (128, 128),
            "the image is the pixels'"
        );
        let e = mae(&img.block_average(8), &ref_block);
        eprintln!("ppm, {iterations} iterations: 8x8 block mean absolute error {e:.6}");
        errors.push(e);
    }
    // Measured: 0.00389, 0.00249, 0.00133 (the noise's t^-1/2 would give
    // 0.5 a step; the radius's bias shrinks more slowly at first).
    assert!(
        errors[0] > errors[1] && errors[1] > errors[2] && errors[2] < 0.6 * errors[0],
        "ppm's block errors do not fall: {errors:?}"
    );
}

/// The cornell-box scaled by 1e-3 and by 1e4 (a scaled root node; light
/// radiance unchanged) renders the same image: with the same seed the paths
/// are the same up to rounding, so the 8 x 8 block difference from the
/// unscaled image is a small part of the difference between two seeds
/// (measured: 0.1 and 0.01 of it; a 3.8% darkening at 1e-3, from an
/// absolute epsilon in the BVH, made it 1.2), and the means agree to 0.5%.
#[test]
fn scene_scale_does_not_change_the_image() {
    let dir = procs::scratch("sppm-scale");
    std::fs::copy(
        procs::repo().join("scenes/cornell-box/scene.bin"),
        dir.join("scene.bin"),
    )
    .unwrap();
    let doc: serde_json::Value =
        serde_json::from_slice(&std::fs::read(cornell()).unwrap()).unwrap();
    let args = [
        "--width",
        "64",
        "--height",
        "64",
        "--iterations",
        "16",
        "--snapshot-every",
        "0",
    ];
    let base = dir.join("base.exr");
    render(&cornell(), &base, &args);
    let other_seed = dir.join("seed.exr");
    render(
        &cornell(),
        &other_seed,
        &[&args[..], &["--seed", "9"]].concat(),
    );
    let base_img = Rgb::read(&base);
    let noise = rmse(
        &base_img.block_average(8),
        &Rgb::read(&other_seed).block_average(8),
    );
    for scale in [1e-3f64, 1e4] {
        let mut d = doc.clone();
        let roots = d["scenes"][0]["nodes"].clone();
        let n = d["nodes"].as_array().unwrap().len();
        d["nodes"]
            .as_array_mut()
            .unwrap()
            .push(serde_json::json!({"scale": [scale, scale, scale], "children": roots}));
        d["scenes"][0]["nodes"] = serde_json::json!([n]);
        let scene = write(&dir, &format!("scaled-{scale}.gltf"), &d);
        let out = dir.join(format!("scaled-{scale}.exr"));
        render(&scene, &out, &args);
        let img = Rgb::read(&out);
        let diff = rmse(&img.block_average(8), &base_img.block_average(8));
        eprintln!("scale {scale}: block difference {diff:.5}, two seeds differ by {noise:.5}");
        assert!(
            diff < 0.35 * noise,
            "scale {scale}: block difference {diff} against a seed-to-seed {noise}"
        );
        let (m, b) = (img.channel_means(), base_img.channel_means());
        for c in 0..3 {
            assert!(
                ((m[c] - b[c]) / b[c]).abs() < 0.005,
                "scale {scale} channel {c}: mean {} vs {}",
                m[c],
                b[c]
            );
        }
    }
}

/// Photons from punctual lights carry the right flux: in a grey corner
/// (floor, back and side wall) lit by a point, a spot or a directional
/// light, SPPM's image mean, half of which is light bounced off the walls,
/// agrees with the path tracer's within 1%. The radius is set small (0.08):
/// at the default for 32 pixels (0.43 m) the disks reach past the walls'
/// edges and SPPM's boundary bias darkens the image by 1.6-1.9% (measured),
/// at 0.08 by 0.2-0.3%.
#[test]
fn punctual_light_photons_match_the_path_tracer() {
    let dir = procs::scratch("sppm-punctual");
    for (name, doc) in sppm_tests::gltf::punctual_corners() {
        let scene = write(&dir, &format!("{name}.gltf"), &doc);
        let (pt, sppm) = (
            dir.join(format!("{name}-pt.exr")),
            dir.join(format!("{name}-sppm.exr")),
        );
        let size = ["--width", "32", "--height", "32"];
        render(
            &scene,
            &pt,
            &[&size[..], &["--integrator", "pt", "--spp", "512"]].concat(),
        );
        render(
            &scene,
            &sppm,
            &[
                &size[..],
                &[
                    "--iterations",
                    "64",
                    "--photons-per-iteration",
                    "20000",
                    "--initial-radius",
                    "0.08",
                ],
            ]
            .concat(),
        );
        let (a, b) = (
            Rgb::read(&pt).channel_means()[0],
            Rgb::read(&sppm).channel_means()[0],
        );
        eprintln!("{name}: pt {a:.5}, sppm {b:.5}");
        assert!(a > 0.01, "{name}: the corner is dark");
        assert!(((b - a) / a).abs() < 0.01, "{name}: sppm {b} vs pt {a}");
    }
}

/// `sppm render` of the Cornell box to `out` with `args`, quiet: the
/// EXR's bytes and what it said.
fn render_bytes(out: &std::path::Path, args: &[&str]) -> (Vec<u8>, String) {
    let o = procs::render_output(&cornell(), out, args);
    (std::fs::read(out).unwrap(), procs::stderr(&o))
}

/// The divided camera pass (each worker traces its own rows' visible
/// points, and they are shared) gives the EXR bytes of the whole pass
/// traced by one worker: with 1, 2 (flat and, past the coordinator's one
/// root, down the tree), 4 and 16 workers, for SPPM with the footprint
/// radii (the default) and PPM, on the Cornell box's mirror and glass;
/// and `auto`, which switches between the two during its trial, too.
#[test]
fn the_divided_camera_pass_gives_the_same_bits() {
    let dir = procs::scratch("sppm-divided");
    for integrator in ["sppm", "ppm"] {
        let common = [
            "--integrator",
            integrator,
            "--width",
            "40",
            "--height",
            "32",
            "--iterations",
            "6",
            "--photons-per-iteration",
            "8000",
            "--photon-batch",
            "500",
            "--seed",
            "9",
        ];
        let image = |name: &str, extra: &[&str]| {
            let out = dir.join(format!("{integrator}-{name}.exr"));
            render_bytes(&out, &[&common[..], extra].concat())
        };
        let (whole, _) = image("whole", &["--workers", "1", "--camera-pass", "whole"]);
        for (name, extra) in [
            ("divided-1", &["--workers", "1"][..]),
            ("divided-2-flat", &["--workers", "2", "--fan-in", "0"][..]),
            ("divided-2", &["--workers", "2"][..]),
            ("divided-4", &["--workers", "4"][..]),
            ("divided-16", &["--workers", "16", "--fan-in", "3"][..]),
        ] {
            let (bytes, _) = image(name, &[extra, &["--camera-pass", "divided"]].concat());
            assert!(
                bytes == whole,
                "{integrator} {name}: not the whole pass's bytes"
            );
        }
        let (bytes, said) = image("auto-2", &["--workers", "2"]);
        assert!(
            bytes == whole,
            "{integrator} auto: not the whole pass's bytes"
        );
        assert!(
            said.contains("sppm: camera pass divided: ")
                || said.contains("sppm: camera pass whole: "),
            "{integrator}: the choice is not said: {said}"
        );
    }
}

/// Big iterations (issue 43, item 3): 16 times the default photons an
/// iteration count as 16 steps of the radius reduction and give each
/// pixel 16 eye rays (the default), 2 of them leaving a visible point,
/// and the image is the same bytes for 1 worker with the whole camera pass
/// and for 2 and 4 with the divided one (whose wire then carries two
/// points a pixel), for SPPM and PPM. The rays and the steps change the
/// image: one ray and one step a big iteration, as before, differ.
#[test]
fn big_iterations_give_the_same_bits_for_any_worker_count() {
    let dir = procs::scratch("sppm-big");
    for integrator in ["sppm", "ppm"] {
        // 40 x 32 regions (PPM: one stratum), 16 times their photons.
        let common = [
            "--integrator",
            integrator,
            "--width",
            "40",
            "--height",
            "32",
            "--iterations",
            "3",
            "--photons-per-iteration",
            "20480",
            "--photon-batch",
            "1000",
            "--eye-points",
            "2",
            "--seed",
            "9",
        ];
        let ppm = if integrator == "ppm" {
            &["--ppm-samples", "1"][..]
        } else {
            &[][..]
        };
        let image = |name: &str, extra: &[&str]| {
            let out = dir.join(format!("{integrator}-{name}.exr"));
            render_bytes(&out, &[&common[..], ppm, extra].concat()).0
        };
        let whole = image("whole", &["--workers", "1", "--camera-pass", "whole"]);
        for (name, extra) in [
            ("divided-2", &["--workers", "2", "--fan-in", "0"][..]),
            ("divided-4", &["--workers", "4", "--fan-in", "2"][..]),
        ] {
            let bytes = image(name, &[extra, &["--camera-pass", "divided"]].concat());
            assert!(
                bytes == whole,
                "{integrator} {name}: not the whole pass's bytes"
            );
        }
        let as_before = image(
            "as-before",
            &[
                "--workers",
                "1",
                "--eye-rays",
                "2",
                "--radius-photons",
                "20480",
            ],
        );
        assert!(
            as_before != whole,
            "{integrator}: the rays and steps changed nothing"
        );
    }
}
