//! A scene as a user brings it: `scenes/blender-room`, built with Blender's
//! Python module and written by Blender's own glTF exporter (smooth-shaded
//! meshes, a normal-mapped wall with the exporter's tangents, an alpha-cut
//! plant card, absorbing glass, a double-sided emissive panel), against the
//! reference Blender's Cycles rendered from the same Blender scene
//! (`scenes/blender-room/README.md`: how, its noise, and the two Cycles
//! settings turned off because glTF has no such terms).
//!
//! The comparisons are those of `tests/sppm.rs`: the mean absolute error of
//! 8 x 8 block averages (128 x 128 pixels: 256 blocks), and the channel
//! means. The bounds are the mean + 4 sd of the errors measured over four
//! seeds (`BOUNDS` below); what a render that misreads one feature of the
//! file scores is in the scene's README, to show the bounds would see it.

use sppm_tests::image::{Rgb, mae};
use sppm_tests::procs;
use std::path::PathBuf;

fn scene() -> PathBuf {
    procs::repo().join("scenes/blender-room/scene.gltf")
}

fn reference() -> Rgb {
    Rgb::read(&procs::repo().join("scenes/blender-room/reference.exr"))
}

const SIZE: [&str; 4] = ["--width", "128", "--height", "128"];

/// Renders the scene with `args` (besides the size) and reads the image.
fn render(name: &str, args: &[&str]) -> Rgb {
    let dir = procs::scratch(&format!("blender-room-{name}"));
    let out = dir.join("out.exr");
    procs::render(&scene(), &out, &[&SIZE[..], args].concat());
    Rgb::read(&out)
}

/// Relative difference of each channel mean from the reference's.
fn mean_offsets(img: &Rgb, reference: &Rgb) -> [f64; 3] {
    let (m, r) = (img.channel_means(), reference.channel_means());
    [0, 1, 2].map(|c| (m[c] - r[c]) / r[c])
}

/// The bounds, from renders at seeds 31 to 34 against the reference
/// (scenes/blender-room/README.md, "How close"):
/// - pt, 1024 samples a pixel: block errors 0.000817 to 0.000993 (mean
///   0.000873, sd 0.000082); channel means +0.008% to +0.102% off the
///   reference (mean +0.054%, sd 0.032%).
/// - SPPM, 512 iterations: block errors 0.001341 to 0.001459 (mean
///   0.001410, sd 0.000050).
///
/// A render of the file with one feature misread scores 0.0035 to 0.0041
/// (no normal map, the plant card opaque, the glass clear) and its channel
/// means 0.7% to 2.3% off.
const PT_BLOCK_BOUND: f64 = 0.000873 + 4.0 * 0.000082;
const PT_MEAN_BOUND: f64 = 0.00054 + 4.0 * 0.00032;
const SPPM_BLOCK_BOUND: f64 = 0.001410 + 4.0 * 0.000050;

/// The path tracer, 1024 samples a pixel, against Cycles.
#[test]
fn the_path_tracer_matches_cycles() {
    let reference = reference();
    let img = render(
        "pt",
        &["--integrator", "pt", "--spp", "1024", "--seed", "31"],
    );
    let e = mae(&img.block_average(8), &reference.block_average(8));
    let offsets = mean_offsets(&img, &reference);
    eprintln!("pt: 8x8 block mean absolute error {e:.6}, channel means {offsets:+.5?}");
    assert!(
        e < PT_BLOCK_BOUND,
        "8x8 block mean absolute error {e}, bound {PT_BLOCK_BOUND}"
    );
    for (c, o) in offsets.iter().enumerate() {
        assert!(
            o.abs() < PT_MEAN_BOUND,
            "channel {c}: mean {:+.3}% off the reference (bound {:.3}%)",
            o * 100.0,
            PT_MEAN_BOUND * 100.0
        );
    }
}

/// SPPM converges to the same image: the block error falls from 32 to 128
/// to 512 iterations, and ends under the bound.
#[test]
fn sppm_converges_to_the_cycles_image() {
    let reference = reference().block_average(8);
    let mut errors = Vec::new();
    for iterations in ["32", "128", "512"] {
        let img = render(
            &format!("sppm-{iterations}"),
            &[
                "--iterations",
                iterations,
                "--seed",
                "31",
                "--snapshot-every",
                "0",
            ],
        );
        let e = mae(&img.block_average(8), &reference);
        eprintln!("sppm, {iterations} iterations: 8x8 block mean absolute error {e:.6}");
        errors.push(e);
    }
    assert!(
        errors[0] > errors[1] && errors[1] > errors[2],
        "sppm's block errors do not fall: {errors:?}"
    );
    assert!(
        errors[2] < SPPM_BLOCK_BOUND,
        "512 iterations: 8x8 block mean absolute error {}, bound {SPPM_BLOCK_BOUND}",
        errors[2]
    );
}
