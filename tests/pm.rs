//! Classic photon mapping end to end: real coordinator, real workers.

use sppm_tests::gltf::{furnace, write};
use sppm_tests::image::{Rgb, rmse};
use sppm_tests::procs;
use std::path::{Path, PathBuf};

fn render(scene: &Path, out: &Path, args: &[&str]) -> String {
    procs::render(scene, out, &[&["--integrator", "pm"][..], args].concat())
}

fn cornell() -> PathBuf {
    procs::cornell()
}

fn mean(img: &Rgb) -> f64 {
    img.channel_means().iter().sum::<f64>() / 3.0
}

/// The white furnace (Le = 1, albedo 0.8) through real processes: 5.0
/// within 3% with final gathering and with the irradiance cache. (The
/// camera sees only the back wall; the worker's unit tests also look into
/// the box's edges.) Measured on main at fea0e15 with seeds 1 to 6, one
/// render's mean varies by 0.76% (gathering) and 0.69% (cache), and the
/// mean of 6 was 0.32% and 0.34% under 5.0 (about 1 standard error): 3%
/// is 4 standard deviations. (The 2% asked before was 2.6 of them.)
#[test]
fn white_furnace_with_final_gathering_and_the_cache() {
    let dir = procs::scratch("pm-furnace");
    let scene = write(&dir, "furnace.gltf", &furnace(0.8, 1.0));
    for extra in [&[][..], &["--irradiance-cache"][..]] {
        let out = dir.join("f.exr");
        let args = [
            &[
                "--width",
                "16",
                "--height",
                "16",
                "--global-photons",
                "100000",
                "--pm-max-radius",
                "0.3",
            ][..],
            extra,
        ]
        .concat();
        render(&scene, &out, &args);
        let m = mean(&Rgb::read(&out));
        eprintln!("furnace {extra:?}: mean {m:.4}");
        assert!((m / 5.0 - 1.0).abs() < 0.03, "{extra:?}: mean {m}");
    }
}

/// pm gives the same EXR bytes with one and two workers, with and without
/// the irradiance cache (small batches, so both share the photon pass).
#[test]
fn one_and_two_workers_give_the_same_bits() {
    let dir = procs::scratch("pm-bits");
    for extra in [
        &["--final-gather", "16"][..],
        &["--irradiance-cache", "0.3"][..],
    ] {
        let common = [
            &[
                "--width",
                "48",
                "--height",
                "40",
                "--spp",
                "1",
                "--global-photons",
                "20000",
                "--caustic-photons",
                "4000",
                "--photon-batch",
                "1500",
                "--tile-size",
                "16",
                "--seed",
                "4",
            ][..],
            extra,
        ]
        .concat();
        let one = dir.join("one.exr");
        let two = dir.join("two.exr");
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
            "{extra:?}: 1 and 2 workers differ"
        );
        assert!(mean(&Rgb::read(&one)) > 0.1);
    }
}

/// The reference averaged down to `w` x `w` (box filter: the mean of the
/// reference's pixels is what a box-filtered pixel `256 / w` times larger sees).
fn reference_at(w: usize) -> Rgb {
    let r = Rgb::read(&procs::repo().join("scenes/cornell-box/reference.exr"));
    r.block_average(r.width / w)
}

/// Mean absolute difference over the blocks with no reference pixel
/// brighter than 5: the light and its mirror image (radiance 16 to 17) are
/// left out. They are emission seen directly or through a mirror, the same
/// for every integrator here, and at a few samples per pixel the noise of
/// their edges (a block partly covered by the light varies by +-0.3) would
/// swamp the photon maps' part of the error. The caustic (up to 3) stays.
/// The mean absolute error, not the RMSE: one render's block RMSE varies
/// from 0.0035 to 0.019 between seeds (a firefly block rules it).
fn masked_mae(a: &Rgb, b: &Rgb, keep: &[bool]) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for i in (0..a.data.len()).filter(|&i| keep[i]) {
        for c in 0..3 {
            sum += (a.data[i][c] as f64 - b.data[i][c] as f64).abs();
            n += 1;
        }
    }
    sum / n as f64
}

/// Channel means over the blocks kept.
fn masked_means(a: &Rgb, keep: &[bool]) -> [f64; 3] {
    let mut m = [0.0; 3];
    let n = keep.iter().filter(|&&k| k).count() as f64;
    for i in (0..a.data.len()).filter(|&i| keep[i]) {
        for (mc, v) in m.iter_mut().zip(a.data[i]) {
            *mc += v as f64 / n;
        }
    }
    m
}

/// For each block of `side` x `side` pixels of `full`: no pixel above 5.
fn dim_blocks(full: &Rgb, side: usize) -> Vec<bool> {
    let (bw, bh) = (full.width / side, full.height / side);
    let mut keep = vec![true; bw * bh];
    for y in 0..bh * side {
        for x in 0..bw * side {
            if full.at(x, y).iter().any(|&v| v > 5.0) {
                keep[(y / side) * bw + x / side] = false;
            }
        }
    }
    keep
}

/// cornell-box against the Mitsuba reference at 128 x 128, with final
/// gathering (2 spp) and with the irradiance cache (4 spp), the mean of
/// two seeds, with the light's blocks left out (see `masked_mae`; the
/// light's edges alone move the whole image's mean by 1 to 2% at 2 samples
/// per pixel). Measured on main with seeds 11 to 18 (the k - 1 estimate
/// of the photon maps in place):
///
/// - channel means: one render's varies by 0.42-0.58% between seeds, so
///   0.30-0.41% for the mean of two; the mean of 8 is off the reference by
///   (0.00, +0.18, +0.22)% with gathering and (-0.42, -0.03, +0.16)% with
///   the cache. Asked: within 2%, the largest bias and 4 of those
///   standard deviations.
/// - the mean absolute error of 8 x 8 block averages of the mean of two
///   renders: 0.00158 (standard deviation 0.00020 over 8 pairs) with
///   gathering, 0.00183 (0.00017) with the cache, whose interpolation
///   shows as the larger error of the mean of 8 (0.00126 against 0.00087).
///   Asked: under the mean + 4 standard deviations, 0.0024 and 0.0025. A
///   2% error everywhere adds about 0.0022.
#[test]
fn cornell_box_against_the_reference() {
    let dir = procs::scratch("pm-cornell");
    let reference = reference_at(128);
    let ref_block = reference.block_average(8);
    let keep = dim_blocks(
        &Rgb::read(&procs::repo().join("scenes/cornell-box/reference.exr")),
        16,
    );
    for (name, extra, bound) in [
        ("final gathering", &["--spp", "2"][..], 0.0024),
        (
            "irradiance cache",
            &["--spp", "4", "--irradiance-cache"][..],
            0.0025,
        ),
    ] {
        let mut imgs = Vec::new();
        for seed in ["1", "2"] {
            let out = dir.join(format!("{}-{seed}.exr", name.replace(' ', "-")));
            let log = render(
                &cornell(),
                &out,
                &[
                    &["--width", "128", "--height", "128", "--seed", seed][..],
                    extra,
                ]
                .concat(),
            );
            eprintln!("{name}, seed {seed}: {log}");
            imgs.push(Rgb::read(&out));
        }
        let pair = imgs[0].average(&imgs[1]);
        let blocks = pair.block_average(8);
        let (m, r) = (
            masked_means(&blocks, &keep),
            masked_means(&ref_block, &keep),
        );
        for c in 0..3 {
            let rel = (m[c] - r[c]) / r[c];
            eprintln!(
                "{name}: channel {c} mean without the light {:.5} vs {:.5} ({:+.2}%)",
                m[c],
                r[c],
                rel * 100.0
            );
            assert!(
                rel.abs() < 0.02,
                "{name}: channel {c} off by {:+.2}%",
                rel * 100.0
            );
        }
        let e = masked_mae(&blocks, &ref_block, &keep);
        eprintln!(
            "{name}: 8x8 block mean absolute error {e:.5}, bound {bound} (all blocks' RMSE {:.5})",
            rmse(&blocks, &ref_block)
        );
        assert!(
            e < bound,
            "{name}: block mean absolute error {e} above {bound}"
        );
    }
}

/// The caustic map's term alone: the glass sphere focuses the light onto
/// the floor below it, so much of the term's energy, and its brightest
/// block, sit in the floor region under the sphere (a twelfth of the
/// image). The rest is the mirror sphere's broad caustic on the
/// ceiling and walls.
#[test]
fn the_caustic_sits_under_the_glass_sphere() {
    let dir = procs::scratch("pm-caustic");
    let out = dir.join("caustic.exr");
    render(
        &cornell(),
        &out,
        &[
            "--width",
            "64",
            "--height",
            "64",
            "--spp",
            "4",
            "--pm-term",
            "caustic",
        ],
    );
    let img = Rgb::read(&out);
    let energy = |x0: usize, x1: usize, y0: usize, y1: usize| -> f64 {
        let mut s = 0.0;
        for y in y0..y1 {
            for x in x0..x1 {
                s += img.at(x, y).iter().map(|&v| v as f64).sum::<f64>();
            }
        }
        s
    };
    let total = energy(0, 64, 0, 64);
    // The floor under the glass sphere (which spans x 0.55..0.95, y 0.6..0.95
    // of the image; the floor below it is y > 0.8).
    let under = energy(35, 62, 51, 64);
    eprintln!(
        "caustic term: total {total:.3}, under the glass sphere {:.1}%",
        100.0 * under / total
    );
    // The region is 351 of 4096 pixels (8.6%); it holds 52.6% of the term
    // at this seed. Asked: at least 40%, a density over 7 x the rest's.
    assert!(total > 0.0);
    assert!(under > 0.4 * total, "{under} of {total}");
    let blocks = img.block_average(8);
    let brightest = (0..blocks.data.len())
        .max_by(|&a, &b| {
            let s = |i: usize| blocks.data[i].iter().sum::<f32>();
            s(a).total_cmp(&s(b))
        })
        .unwrap();
    let (bx, by) = (brightest % 8, brightest / 8);
    assert!(
        (4..8).contains(&bx) && by >= 6,
        "brightest block ({bx}, {by})"
    );
}

/// The caustic map's flux against a closed form: a point light (I = 10)
/// at height 1 over a diffuse plane (albedo 0.5) with an ideal mirror at
/// height 2 above it. The only caustic paths are light, mirror, plane,
/// whose radiance is that of the light's image at H = 3:
/// L(rho) = A / pi * I H / (H^2 + rho^2)^(3/2). The caustic term alone
/// (`--pm-term caustic`) over the view ([-1, 1]^2 of the plane) must
/// average that within 4 standard deviations of one render's mean: 0.26%,
/// measured with seeds 3 to 8 (whose mean was 0.06% +- 0.11% under the
/// closed form). k = 20 photons per estimate, so that the k-nearest
/// estimate's old bias, k / (k - 1), would be 5.3%; at k = 100, with
/// k / (pi r_k^2), this render was 0.74% +- 0.17% too bright.
#[test]
fn the_caustic_map_carries_the_mirror_caustic_flux() {
    use sppm_tests::gltf::light_under_mirror;
    let dir = procs::scratch("pm-caustic-flux");
    let (a, i, h) = (0.5f64, 10.0f64, 3.0f64);
    let scene = write(&dir, "mirror.gltf", &light_under_mirror(a as f32, i as f32));
    let w = 32usize;
    // The exact image mean: L averaged over each pixel's square (8 x 8
    // points), then over the pixels.
    let lc = |rho2: f64| a / std::f64::consts::PI * i * h / (h * h + rho2).powf(1.5);
    let mut want = 0.0;
    for y in 0..w * 8 {
        for x in 0..w * 8 {
            let (u, v) = (
                2.0 * (x as f64 + 0.5) / (w * 8) as f64 - 1.0,
                2.0 * (y as f64 + 0.5) / (w * 8) as f64 - 1.0,
            );
            want += lc(u * u + v * v) / (w * w * 64) as f64;
        }
    }
    let out = dir.join("caustic.exr");
    render(
        &scene,
        &out,
        &[
            "--width",
            "32",
            "--height",
            "32",
            "--spp",
            "1",
            "--pm-term",
            "caustic",
            "--pm-k",
            "20",
            "--caustic-photons",
            "1600000",
            "--seed",
            "11",
        ],
    );
    let m = mean(&Rgb::read(&out));
    eprintln!(
        "caustic term mean {m:.5}, closed form {want:.5} ({:+.2}%)",
        (m / want - 1.0) * 100.0
    );
    assert!((m - want).abs() < 4.0 * 0.0026 * want, "{m} vs {want}");
}

/// Punctual lights in classic photon mapping: the grey corner lit by a
/// point, a spot or a directional light, pm's image mean (direct light by
/// next-event estimation, the bounced half from the photon maps) against
/// the path tracer's at 512 spp. Measured on main at 944e092, one render's
/// mean varies between seeds by 0.23%, 0.09% and 0.55% for pm (seeds 1-5)
/// and 0.06%, 0.11% and 0.08% for pt (seeds 2-5); pm's mean of 5 was
/// 0.13%, 0.28% and 0.28% under pt's. Asked: within that bias plus 4
/// standard deviations of the difference: 1.1%, 0.85% and 2.5%.
#[test]
fn punctual_lights_match_the_path_tracer() {
    let dir = procs::scratch("pm-punctual");
    let tolerance = [("point", 0.011), ("spot", 0.0085), ("directional", 0.025)];
    for ((name, doc), (tname, tol)) in sppm_tests::gltf::punctual_corners()
        .into_iter()
        .zip(tolerance)
    {
        assert_eq!(name, tname);
        let scene = write(&dir, &format!("{name}.gltf"), &doc);
        let (pt, pm) = (
            dir.join(format!("{name}-pt.exr")),
            dir.join(format!("{name}-pm.exr")),
        );
        let size = ["--width", "32", "--height", "32"];
        procs::render(
            &scene,
            &pt,
            &[&size[..], &["--integrator", "pt", "--spp", "512"]].concat(),
        );
        render(&scene, &pm, &[&size[..], &["--seed", "11"]].concat());
        let (a, b) = (mean(&Rgb::read(&pt)), mean(&Rgb::read(&pm)));
        eprintln!(
            "{name}: pt {a:.5}, pm {b:.5} ({:+.2}%)",
            (b / a - 1.0) * 100.0
        );
        assert!(a > 0.01, "{name}: the corner is dark");
        assert!(((b - a) / a).abs() < tol, "{name}: pm {b} vs pt {a}");
    }
}
