//! Bad input gets a clear one-line error naming the file and what is
//! wrong, a non-zero exit and no panic; a scene with no light renders black
//! with a warning.

use serde_json::json;
use sppm_tests::gltf::{Mesh, document, lambert, write};
use sppm_tests::image::Rgb;
use sppm_tests::procs;
use sppm_tests::refusal::{assert_clear_error, run, small_render, triangle_scene};

#[test]
fn missing_file() {
    let dir = procs::scratch("bad-missing");
    assert_clear_error(&dir.join("nope.gltf"), "cannot read");
}

#[test]
fn invalid_json() {
    let dir = procs::scratch("bad-json");
    let p = dir.join("broken.gltf");
    std::fs::write(&p, b"{\"asset\": {\"version\": \"2.0\"}, \"nodes\": [").unwrap();
    assert_clear_error(&p, "not a valid glTF");
}

#[test]
fn buffer_shorter_than_declared() {
    let dir = procs::scratch("bad-short");
    let mut doc = triangle_scene();
    doc["buffers"][0]["byteLength"] = json!(4096);
    doc["bufferViews"][0]["byteLength"] = json!(4096);
    assert_clear_error(&write(&dir, "short.gltf", &doc), "byteLength is 4096");
}

#[test]
fn accessor_past_the_end_of_its_buffer() {
    let dir = procs::scratch("bad-accessor");
    let mut doc = triangle_scene();
    doc["accessors"][0]["count"] = json!(300);
    assert_clear_error(&write(&dir, "accessor.gltf", &doc), "reaches past the end");
}

#[test]
fn missing_external_buffer() {
    let dir = procs::scratch("bad-external");
    let mut doc = triangle_scene();
    doc["buffers"][0]["uri"] = json!("gone.bin");
    assert_clear_error(&write(&dir, "external.gltf", &doc), "gone.bin");
}

#[test]
fn index_out_of_range() {
    let dir = procs::scratch("bad-index");
    let mut doc = triangle_scene();
    // Vertex data (36 bytes) then three u16 indices 0, 1, 99 (+2 padding).
    let mut bin: Vec<u8> = Vec::new();
    for v in [[-1f32, -1.0, -3.0], [1.0, -1.0, -3.0], [0.0, 1.0, -3.0]] {
        for c in v {
            bin.extend_from_slice(&c.to_le_bytes());
        }
    }
    for i in [0u16, 1, 99, 0] {
        bin.extend_from_slice(&i.to_le_bytes());
    }
    std::fs::write(dir.join("index.bin"), &bin).unwrap();
    doc["buffers"] = json!([{"byteLength": bin.len(), "uri": "index.bin"}]);
    doc["bufferViews"] = json!([
        {"buffer": 0, "byteOffset": 0, "byteLength": 36},
        {"buffer": 0, "byteOffset": 36, "byteLength": 6}
    ]);
    doc["accessors"]
        .as_array_mut()
        .unwrap()
        .push(json!({"bufferView": 1, "componentType": 5123, "count": 3, "type": "SCALAR"}));
    doc["meshes"][0]["primitives"][0]["indices"] = json!(1);
    assert_clear_error(
        &write(&dir, "index.gltf", &doc),
        "index 2 is 99, but there are only 3 vertices",
    );
}

#[test]
fn nan_vertex() {
    let dir = procs::scratch("bad-nan");
    let mut doc = document(
        &[Mesh {
            triangles: vec![[[-1.0, -1.0, -3.0], [f32::NAN, -1.0, -3.0], [0.0, 1.0, -3.0]]],
            material: lambert([0.5; 3], [1.0; 3]),
        }],
        Some(([0.0, 0.0, 0.0], 0.8)),
    );
    // min/max cannot hold a NaN in JSON (they came out null): finite stand-ins.
    doc["accessors"][0]["min"] = json!([-1.0, -1.0, -3.0]);
    doc["accessors"][0]["max"] = json!([1.0, 1.0, -3.0]);
    assert_clear_error(
        &write(&dir, "nan.gltf", &doc),
        "POSITION of vertex 1 is not finite",
    );
}

#[test]
fn no_camera() {
    let dir = procs::scratch("bad-camera");
    let doc = document(
        &[Mesh {
            triangles: vec![[[-1.0, -1.0, -3.0], [1.0, -1.0, -3.0], [0.0, 1.0, -3.0]]],
            material: lambert([0.5; 3], [1.0; 3]),
        }],
        None,
    );
    assert_clear_error(&write(&dir, "nocam.gltf", &doc), "no perspective camera");
}

#[test]
fn no_light_renders_black_with_a_warning() {
    let dir = procs::scratch("no-light");
    let mut doc = triangle_scene();
    doc["materials"][0]["emissiveFactor"] = json!([0.0, 0.0, 0.0]);
    let scene = write(&dir, "dark.gltf", &doc);
    let out = dir.join("dark.exr");
    let (ok, err) = run(&scene, &out, &[]);
    assert!(ok, "a scene without light must render: {err}");
    assert!(
        err.contains("warning") && err.contains("no light"),
        "no warning: {err}"
    );
    let img = Rgb::read(&out);
    assert!(
        img.data.iter().all(|p| *p == [0.0; 3]),
        "a scene without light must be black"
    );
}

#[test]
fn bad_command_line_values_are_refused() {
    let dir = procs::scratch("bad-cli");
    let scene = procs::repo().join("scenes/cornell-box/scene.gltf");
    for (flag, value) in [
        ("--spp", "0"),
        ("--width", "0"),
        ("--workers", "0"),
        ("--width", "abc"),
        ("--alpha", "1.5"),
        ("--alpha", "0"),
        ("--time-limit", "-1"),
        ("--initial-radius", "nan"),
        ("--radius-footprints", "0"),
        ("--radius-footprints", "nan"),
        ("--radius-footprints", "1e5"),
        ("--iterations", "0"),
        ("--aperture", "-0.1"),
        ("--focus-distance", "0"),
        ("--shutter", "x,1"),
        ("--photon-batch", "0"),
        ("--global-photons", "0"),
        ("--caustic-photons", "-3"),
        ("--pm-k", "0"),
        ("--pm-max-radius", "0"),
        ("--final-gather", "0"),
        ("--irradiance-cache", "0"),
        ("--irradiance-cache", "inf"),
        ("--pm-term", "glossy"),
        ("--target-error", "0"),
        ("--confidence", "1"),
        ("--target-coverage", "0"),
        ("--error-floor", "-1"),
        ("--kernel", "box"),
        ("--photon-sampler", "halton"),
        ("--camera-sampler", "halton"),
        ("--specular-paths", "0"),
        ("--specular-paths", "257"),
        ("--edge-paths", "0"),
        ("--edge-paths", "257"),
        ("--eye-rays", "0"),
        ("--eye-rays", "257"),
        ("--eye-points", "0"),
        ("--radius-photons", "0"),
        ("--chain-photons", "0"),
        ("--chain-photons", "1048577"),
        ("--ppm-samples", "0"),
        ("--ppm-samples", "5"),
        ("--ppm-samples", "81"),
        // Finite in f64, but past a Duration (which panicked) or past f32
        // where the workers trace (inf or 0 there).
        ("--time-limit", "1e300"),
        ("--deadline", "1e300"),
        ("--initial-radius", "1e39"),
        ("--aperture", "1e39"),
        ("--focus-distance", "1e-50"),
        ("--pm-max-radius", "1e39"),
    ] {
        let o = procs::sppm()
            .arg("render")
            .arg(&scene)
            .arg("--out")
            .arg(dir.join("x.exr"))
            .arg(format!("{flag}={value}"))
            .output()
            .unwrap();
        let err = procs::stderr(&o);
        assert!(!o.status.success(), "{flag} {value} was accepted");
        assert!(
            err.contains(flag) && !err.contains("panicked"),
            "{flag} {value}: {err}"
        );
    }
    // A shutter that closes before it opens, or has one time, is refused by name.
    for shutter in ["1,0", "0.5"] {
        let (ok, err) = run(&scene, &dir.join("s.exr"), &["--shutter", shutter]);
        assert!(
            !ok && err.contains("--shutter"),
            "--shutter {shutter}: {err}"
        );
    }
    // More eye points than eye rays: the points are those rays'.
    let (ok, err) = run(
        &scene,
        &dir.join("e.exr"),
        &["--eye-rays", "2", "--eye-points", "3"],
    );
    assert!(
        !ok && err.contains("--eye-points 3 is more than --eye-rays 2"),
        "{err}"
    );
    // Photon mapping, and the disk kernel, refuse what they cannot do, by name.
    for (args, named) in [
        (
            &["--integrator", "pm", "--checkpoint", "c.ckpt"][..],
            "--checkpoint",
        ),
        (&["--integrator", "pm", "--shutter", "0,1"][..], "--shutter"),
        (
            &["--integrator", "pt", "--max-photon-depth", "3"][..],
            "--max-photon-depth is for --integrator sppm and ppm",
        ),
        (
            &["--integrator", "pm", "--pm-direct", "--irradiance-cache"][..],
            "--pm-direct",
        ),
        (
            &["--kernel", "disk", "--target-error", "0.1"][..],
            "--target-error",
        ),
        (&["--ppm-samples", "4"][..], "--ppm-samples"),
    ] {
        let (ok, err) = run(&scene, &dir.join("p.exr"), args);
        assert!(
            !ok && err.contains(named) && !err.contains("panicked"),
            "{args:?}: {err}"
        );
    }
    // PPM's strata that would make more regions a side than a worker takes,
    // or more regions than a render may have, are refused.
    for (size, named) in [
        (["9000", "1"], "--width 9000 with --ppm-samples 64"),
        (["1000", "1000"], "with --ppm-samples 64: 64000000 regions"),
    ] {
        let o = procs::sppm()
            .arg("render")
            .arg(&scene)
            .arg("--out")
            .arg(dir.join("big.exr"))
            .args(["--integrator", "ppm", "--ppm-samples", "64"])
            .args(["--width", size[0], "--height", size[1]])
            .output()
            .unwrap();
        let err = procs::stderr(&o);
        assert!(!o.status.success() && err.contains(named), "{err}");
    }
    // A missing output folder is made; one that cannot be (under a file) is named.
    let (ok, err) = run(&scene, &dir.join("new/folder/x.exr"), &[]);
    assert!(ok && dir.join("new/folder/x.png").exists(), "{err}");
    std::fs::write(dir.join("file"), b"").unwrap();
    let (ok, err) = run(&scene, &dir.join("file/x.exr"), &[]);
    assert!(
        !ok && err.contains("cannot create the output folder"),
        "{err}"
    );
}

/// Budgets and flags that misled: each refused with a line naming the
/// flags, or doing what the flags say.
#[test]
fn budgets_hold_and_flags_mean_what_they_say() {
    let dir = procs::scratch("budgets");
    let scene = procs::repo().join("scenes/cornell-box/scene.gltf");
    let refused = |args: &[&str], named: &[&str]| {
        let o = procs::sppm().arg("render").args(args).output().unwrap();
        let err = procs::stderr(&o);
        assert!(!o.status.success(), "{args:?} was accepted");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        for n in named {
            assert!(
                err.contains(n),
                "{args:?}: the error does not say {n:?}: {err}"
            );
        }
    };
    let scene_arg = scene.to_str().unwrap();
    // An output that is not an EXR (its preview would overwrite it).
    let png = dir.join("x.png");
    refused(
        &[scene_arg, "--out", png.to_str().unwrap()],
        &["--out", ".exr"],
    );
    assert!(!png.exists());
    // An image past the pixel budget, for every integrator: refused before
    // any allocation (65536 x 65536 aborted on 160 GB).
    let big = dir.join("big.exr");
    for integrator in ["sppm", "pt", "pm", "ppm"] {
        refused(
            &[
                scene_arg,
                "--out",
                big.to_str().unwrap(),
                "--integrator",
                integrator,
                "--width",
                "65536",
                "--height",
                "65536",
            ],
            &["--width 65536 --height 65536", "2^25"],
        );
    }
    // An iteration cut into 2^40 jobs (it aborted on 16 TB).
    refused(
        &[
            scene_arg,
            "--out",
            big.to_str().unwrap(),
            "--width",
            "16",
            "--height",
            "16",
            "--photons-per-iteration",
            "1099511627776",
            "--photon-batch",
            "1",
        ],
        &[
            "--photons-per-iteration 1099511627776",
            "--photon-batch 1",
            "2^20",
        ],
    );
    assert!(!big.exists());
    // `--connect` takes one value: the scene after it is still the scene
    // (it was swallowed: "the following required arguments were not
    // provided"), and the error names the address that could not be reached.
    let closed = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = closed.local_addr().unwrap().to_string();
    drop(closed);
    let out = dir.join("c.exr");
    let o = procs::sppm()
        .args(["render", "--connect", &addr, scene_arg, "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let err = procs::stderr(&o);
    assert!(!o.status.success() && err.contains(&addr), "{err}");
    assert!(!err.contains("required arguments"), "{err}");
    // A time limit given alone is what the render runs to, not the default
    // 64 iterations (at 16 x 16 an iteration takes milliseconds).
    let o = small_render(&scene, &dir.join("t.exr"), &["--time-limit", "3"])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{said} {}", procs::stderr(&o));
    let line = said.lines().find(|l| l.starts_with("sppm: wrote")).unwrap();
    let iterations: u64 = (line.split(" iterations)").next())
        .and_then(|a| a.rsplit(", ").next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no iteration count in {line}"));
    let seconds: f64 = line
        .split(" in ")
        .nth(1)
        .and_then(|r| r.split(" s:").next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no time in {line}"));
    assert!(iterations > 64 && seconds >= 3.0, "{line}");
}
