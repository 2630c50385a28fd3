//! `sppm render --aovs albedo,normal,depth` (issue 46): the guides a
//! denoiser takes, written beside the image, the same bytes for any
//! number of workers and any tiling, and true to the scene where it can
//! be worked out by hand (scenes/blender-room: the floor and the back
//! wall, whose albedo, normal and distance its README gives).

use sppm_tests::image::Rgb;
use sppm_tests::procs;
use std::path::{Path, PathBuf};

fn scene() -> PathBuf {
    procs::repo().join("scenes/blender-room/scene.gltf")
}

/// One channel of an EXR (the depth's `Y`).
fn read_plane(path: &Path) -> (usize, Vec<f32>) {
    use exr::prelude::*;
    let img = read_first_flat_layer_from_file(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    let layer = &img.layer_data;
    let ch = &layer.channel_data.list;
    assert_eq!(ch.len(), 1, "{}: one channel", path.display());
    assert_eq!(ch[0].name, Text::from("Y"));
    let v = match &ch[0].sample_data {
        FlatSamples::F32(v) => v.clone(),
        other => panic!("depth samples are {other:?}"),
    };
    (layer.size.width(), v)
}

const SIDE: usize = 64;

fn render(dir: &Path, name: &str, extra: &[&str]) -> PathBuf {
    let out = dir.join(format!("{name}.exr"));
    let side = SIDE.to_string();
    let mut args = vec![
        "--integrator",
        "pt",
        "--spp",
        "1",
        "--width",
        &side,
        "--height",
        &side,
        "--aovs",
        "albedo,normal,depth",
    ];
    args.extend_from_slice(extra);
    procs::render(&scene(), &out, &args);
    out
}

#[test]
fn the_guides_are_the_scenes_and_the_same_bytes_for_any_workers() {
    let dir = procs::scratch("aovs");
    let one = render(&dir, "one", &["--workers", "1"]);
    let two = render(&dir, "two", &["--workers", "2", "--tile-size", "16"]);
    for guide in ["albedo", "normal", "depth"] {
        let file = |o: &Path| o.with_file_name(format!("{}.{guide}.exr", procs_stem(o)));
        let (a, b) = (
            std::fs::read(file(&one)).unwrap(),
            std::fs::read(file(&two)).unwrap(),
        );
        assert!(a == b, "{guide}: two workers gave other bytes than one");
    }
    let albedo = Rgb::read(&dir.join("one.albedo.exr"));
    let normal = Rgb::read(&dir.join("one.normal.exr"));
    let (w, depth) = read_plane(&dir.join("one.depth.exr"));
    assert_eq!((albedo.width, normal.width, w), (SIDE, SIDE, SIDE));

    // The bottom row's middle sees the floor (Lambert 0.75, normal +Y in
    // glTF's frame): the camera is 1 m above it, looking level, with a
    // vertical field of view of 42 degrees, so a ray through image row y
    // (of SIDE) meets it at 1 / ((2 y / SIDE - 1) tan 21deg) m along the
    // view axis. Every sample of the pixel lies between its two edges.
    let (x, y) = (SIDE / 2, SIDE - 1);
    let a = albedo.at(x, y);
    assert!(
        a.iter().all(|c| (c - 0.75).abs() < 1e-6),
        "floor albedo {a:?}"
    );
    let n = normal.at(x, y);
    assert!(
        (n[1] - 1.0).abs() < 1e-6 && n[0].abs() < 1e-6 && n[2].abs() < 1e-6,
        "floor normal {n:?}"
    );
    let tan = 21f64.to_radians().tan();
    let at_row = |row: f64| 1.0 / ((2.0 * row / SIDE as f64 - 1.0) * tan);
    let d = depth[y * SIDE + x] as f64;
    assert!(
        at_row(y as f64 + 1.0) < d && d < at_row(y as f64),
        "floor depth {d} outside [{}, {}]",
        at_row(y as f64 + 1.0),
        at_row(y as f64)
    );

    // The top row's middle sees the ceiling (normal -Y), the floor
    // mirrored. A normal is a unit vector, or a mean of them, everywhere.
    let n = normal.at(x, 0);
    assert!((n[1] + 1.0).abs() < 1e-6, "ceiling normal {n:?}");
    for (i, n) in normal.data.iter().enumerate() {
        let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
        assert!(len <= 1.0 + 1e-5, "pixel {i}: normal {n:?} longer than 1");
    }
    // The glass cube is looked through: no pixel's albedo is glass's white.
    assert!(
        albedo
            .data
            .iter()
            .all(|a| a.iter().all(|&c| c <= 0.8 + 1e-6)),
        "an albedo above the scene's brightest (0.8)"
    );
    // The box's open side fills the view, so every pixel has a surface
    // (none the "no surface" depth), and the back wall, 4.6 m from the
    // camera, is the farthest.
    assert!(
        depth.iter().all(|&d| d > 0.0 && d <= 4.6 + 1e-4),
        "depth range"
    );
}

fn procs_stem(p: &Path) -> String {
    p.file_stem().unwrap().to_string_lossy().into_owned()
}
