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
/// within 2% with final gathering and with the irradiance cache. (The
/// camera sees only the back wall; the worker's unit tests also look into
/// the box's edges.)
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
        assert!((m / 5.0 - 1.0).abs() < 0.02, "{extra:?}: mean {m}");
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

/// RMSE over the blocks with no reference pixel brighter than 5: the light
/// and its mirror image (radiance 16 to 17) are left out. They are
/// emission seen directly or through a mirror, the same for every
/// integrator here, and at a few samples per pixel the noise of their
/// edges (a block partly covered by the light varies by +-0.3) would
/// swamp the photon maps' part of the error. The caustic (up to 3) stays.
fn masked_rmse(a: &Rgb, b: &Rgb, keep: &[bool]) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for i in (0..a.data.len()).filter(|&i| keep[i]) {
        for c in 0..3 {
            let d = a.data[i][c] as f64 - b.data[i][c] as f64;
            sum += d * d;
            n += 1;
        }
    }
    (sum / n as f64).sqrt()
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
/// gathering and with the irradiance cache: channel means within 2% and
/// the RMSE of 8 x 8 block averages, both with the light's blocks left out
/// (see `masked_rmse`; the light's edges alone move the whole image's mean
/// by 1 to 2% at 2 samples per pixel),
/// within a bound made of what is known:
///
/// - our noise, measured as the block difference of two seeds / sqrt 2;
/// - the reference's noise (its README: 0.0015 per 4 x 4 block, so about
///   0.0004 per 16 x 16 block of its pixels);
/// - the density estimate's bias, which no second seed shows: allowed 2%
///   of the image mean per block (the tolerance for the means).
///
/// The cache may not add more than half the bound to the plain gather's error.
#[test]
fn cornell_box_against_the_reference() {
    let dir = procs::scratch("pm-cornell");
    let reference = reference_at(128);
    let ref_block = reference.block_average(8);
    let keep = dim_blocks(
        &Rgb::read(&procs::repo().join("scenes/cornell-box/reference.exr")),
        16,
    );
    let bias = 0.02 * mean(&reference);
    let ref_noise = 0.0015 / 4.0;
    let mut errors = Vec::new();
    for (name, extra) in [
        ("final gathering", &["--spp", "2"][..]),
        (
            "irradiance cache",
            &["--spp", "4", "--irradiance-cache"][..],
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
        let img = &imgs[0];
        let blocks: Vec<Rgb> = imgs.iter().map(|i| i.block_average(8)).collect();
        let (m, r) = (
            masked_means(&blocks[0], &keep),
            masked_means(&ref_block, &keep),
        );
        let (mall, rall) = (img.channel_means(), reference.channel_means());
        for c in 0..3 {
            let rel = (m[c] - r[c]) / r[c];
            eprintln!(
                "{name}: channel {c} mean without the light {:.5} vs {:.5} ({:+.2}%); with it {:.5} vs {:.5}",
                m[c],
                r[c],
                rel * 100.0,
                mall[c],
                rall[c]
            );
            assert!(
                rel.abs() < 0.02,
                "{name}: channel {c} off by {:+.2}%",
                rel * 100.0
            );
        }
        let noise = masked_rmse(&blocks[0], &blocks[1], &keep) / 2f64.sqrt();
        let bound = (noise * noise + ref_noise * ref_noise + bias * bias).sqrt();
        let e = masked_rmse(&blocks[0], &ref_block, &keep);
        eprintln!(
            "{name}: 8x8 block RMSE {e:.5} (all blocks {:.5}), bound {bound:.5} (noise {noise:.5}, bias allowance {bias:.5})",
            rmse(&blocks[0], &ref_block)
        );
        assert!(e < bound, "{name}: block RMSE {e} above {bound}");
        errors.push((e, bound));
    }
    assert!(
        errors[1].0 < errors[0].0 + 0.5 * errors[0].1,
        "the cache adds too much error: {errors:?}"
    );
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
