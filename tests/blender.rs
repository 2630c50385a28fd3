//! The Blender add-on (blender/sppm_blender, issue 46), in Blender itself:
//! `bpy` (Blender 5.0.1 as a Python module, Python 3.11), which `.ci/run`
//! installs in /tmp/sppm-ci-bpy (or name another interpreter with
//! SPPM_BPY_PYTHON). `blender/tests/run_addon.py` installs the add-on from
//! its zip, builds scenes/blender-room with its make_scene.py, renders it
//! with the engine SPPM through F12's operator and leaves behind what
//! Blender made: each pass through the compositor's File Output node, the
//! compositor's Denoise node (OpenImageDenoise) fed the SPPM passes, and
//! the reports Blender showed. Checked here: the render result is, to the
//! bit, what `sppm render` gives for the same export and settings; the
//! passes are the renderer's guides; Escape stops the renderer and keeps
//! its image; a refused scene, a missing binary and workers that cannot be
//! reached are reported in the renderer's (or the add-on's) words.

use sppm_tests::procs;
use std::path::{Path, PathBuf};
use std::process::Command;

fn python() -> PathBuf {
    let p = std::env::var_os("SPPM_BPY_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from("/tmp/sppm-ci-bpy/bin/python"));
    let ok = Command::new(&p)
        .args(["-c", "import bpy"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    assert!(
        ok,
        "{} cannot import bpy: python3.11 -m venv /tmp/sppm-ci-bpy && /tmp/sppm-ci-bpy/bin/pip install bpy==5.0.1 numpy (.ci/run does), or set SPPM_BPY_PYTHON",
        p.display()
    );
    p
}

/// One case of run_addon.py; its JSON.
fn case(dir: &Path, name: &str, tag: &str) -> serde_json::Value {
    let o = Command::new(python())
        .arg(procs::repo().join("blender/tests/run_addon.py"))
        .arg("--bin")
        .arg(procs::bin_dir())
        .arg("--out")
        .arg(dir)
        .args(["--case", name])
        .env("SPPM_BLENDER_TEST_TAG", tag)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "run_addon.py --case {name} failed: {}\n{}",
        procs::stderr(&o),
        procs::stdout(&o)
    );
    let text = std::fs::read_to_string(dir.join(format!("{name}.json"))).unwrap();
    serde_json::from_str(&text).unwrap()
}

/// An EXR's channels by name, each row-major, top row first.
fn channels(path: &Path) -> std::collections::BTreeMap<String, Vec<f32>> {
    use exr::prelude::*;
    let img = read_first_flat_layer_from_file(path)
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", path.display()));
    img.layer_data
        .channel_data
        .list
        .iter()
        .map(|c| {
            let v = match &c.sample_data {
                FlatSamples::F32(v) => v.clone(),
                FlatSamples::F16(v) => v.iter().map(|h| h.to_f32()).collect(),
                FlatSamples::U32(v) => v.iter().map(|&u| u as f32).collect(),
            };
            (c.name.to_string(), v)
        })
        .collect()
}

fn reports_of(v: &serde_json::Value, kind: &str) -> Vec<String> {
    v["reports"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|r| r["type"] == kind)
        .map(|r| r["message"].as_str().unwrap().to_string())
        .collect()
}

/// Processes whose environment holds `tag`: what the add-on started and
/// left running.
fn tagged(tag: &str) -> Vec<String> {
    let mut found = Vec::new();
    for e in std::fs::read_dir("/proc").unwrap().flatten() {
        let env = std::fs::read(e.path().join("environ")).unwrap_or_default();
        let needle = format!("SPPM_BLENDER_TEST_TAG={tag}");
        if env.split(|&b| b == 0).any(|kv| kv == needle.as_bytes()) {
            let cmd = std::fs::read(e.path().join("cmdline")).unwrap_or_default();
            found.push(String::from_utf8_lossy(&cmd).replace('\0', " "));
        }
    }
    found
}

fn image_side(v: &serde_json::Value) -> usize {
    v["size"][0].as_u64().unwrap() as usize
}

#[test]
fn blender_renders_with_sppm_and_fills_the_passes_and_reports() {
    let dir = procs::scratch("blender");
    let tag = format!("{}-{}", std::process::id(), dir.display());

    // F12: the render result against `sppm render` of the same export.
    let r = case(&dir, "render", &tag);
    assert_eq!(reports_of(&r, "ERROR"), Vec::<String>::new(), "{r}");
    let kept = dir.join("kept/render");
    let side = image_side(&r).to_string();
    // The settings run_addon.py chose (it writes them in its JSON), as a
    // user would type them.
    let seed = r["settings"]["seed"].as_u64().unwrap().to_string();
    let iterations = r["settings"]["iterations"].as_u64().unwrap().to_string();
    let settings = [
        "--width",
        &side,
        "--height",
        &side,
        "--integrator",
        "sppm",
        "--seed",
        &seed,
        "--iterations",
        &iterations,
    ];
    let cli = dir.join("cli.exr");
    let with_guides = [&settings[..], &["--aovs", "albedo,normal,depth"]].concat();
    procs::render(&kept.join("scene.gltf"), &cli, &with_guides);
    assert!(
        std::fs::read(&cli).unwrap() == std::fs::read(kept.join("render.exr")).unwrap(),
        "the add-on's sppm render gave other bytes than the command line's"
    );
    // The export keeps what the renderer reads: the same scene exported by
    // make_scene.py with the settings its README gives (whose render
    // matches Cycles: tests/blender_room.rs) renders to the same bytes.
    let shipped = dir.join("shipped.exr");
    let scene = procs::repo().join("scenes/blender-room/scene.gltf");
    procs::render(&scene, &shipped, &settings);
    assert!(
        std::fs::read(&cli).unwrap() == std::fs::read(&shipped).unwrap(),
        "the add-on's export renders other than scenes/blender-room/scene.gltf"
    );
    let ours = channels(&cli);
    let image = channels(&dir.join("render-image.exr"));
    for c in ["R", "G", "B"] {
        assert!(
            image[c] == ours[c],
            "Combined {c}: not the renderer's image"
        );
    }
    let albedo = channels(&dir.join("render-albedo.exr"));
    let our_albedo = channels(&dir.join("cli.albedo.exr"));
    for c in ["R", "G", "B"] {
        assert!(albedo[c] == our_albedo[c], "Denoising Albedo {c}");
    }
    // Normals come back in Blender's frame: glTF's (x, y, z) is (x, -z, y).
    let normal = channels(&dir.join("render-normal.exr"));
    let our_normal = channels(&dir.join("cli.normal.exr"));
    let negated: Vec<f32> = our_normal["B"].iter().map(|v| -v).collect();
    assert!(normal["X"] == our_normal["R"], "Denoising Normal X");
    assert!(normal["Y"] == negated, "Denoising Normal Y = -z");
    assert!(normal["Z"] == our_normal["G"], "Denoising Normal Z = y");
    let depth = channels(&dir.join("render-depth.exr"));
    let our_depth = channels(&dir.join("cli.depth.exr"));
    assert!(depth["R"] == our_depth["Y"], "Depth");
    let error = channels(&dir.join("render-error.exr"));
    let our_error = channels(&dir.join("cli.error.exr"));
    for c in ["R", "G", "B"] {
        assert!(error[c] == our_error[c], "SPPM Error {c}");
    }
    // Blender's Denoise node, fed the SPPM passes, denoised: against the
    // Cycles reference (128 x 128, averaged 2 x 2 to the render's 64 x
    // 64), 8 noisy iterations' RMSE is 1.88 of the reference's mean and the
    // denoised image's 0.83 (this seed; OpenImageDenoise is deterministic on
    // one machine, and may differ in the last bits on another): at least
    // 2x lower is asked. Without the guides' albedo and normal, the node
    // blurs the walls' edges and textures into the light.
    use sppm_tests::image::{Rgb, rmse};
    let reference = Rgb::read(&procs::repo().join("scenes/blender-room/reference.exr"));
    assert_eq!(reference.width, 2 * image_side(&r));
    let reference = reference.block_average(2);
    let noisy = rmse(&Rgb::read(&dir.join("render-image.exr")), &reference);
    let denoised = rmse(&Rgb::read(&dir.join("render-denoised.exr")), &reference);
    assert!(
        denoised < 0.5 * noisy,
        "the Denoise node gave RMSE {denoised} against the render's {noisy}"
    );
    // The status line showed the renderer's progress and photons/s.
    let shown: Vec<String> = r["shown"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["status"].as_str().unwrap().to_string())
        .collect();
    assert!(
        shown.iter().any(|s| s.starts_with("SPPM: done.")),
        "{shown:?}"
    );

    // Escape 6 s into a render of a 600 s time limit: the renderer stops
    // after its iteration, its image is the render result, nothing is left
    // running.
    let c = case(&dir, "cancel", &tag);
    assert_eq!(reports_of(&c, "ERROR"), Vec::<String>::new(), "{c}");
    let secs = c["seconds"].as_f64().unwrap();
    assert!(secs < 30.0, "the render took {secs} s to stop");
    let shown = c["shown"].to_string();
    assert!(
        shown.contains("M photons/s") && shown.contains("(median)"),
        "{shown}"
    );
    assert!(shown.contains("SPPM: stopped."), "{shown}");
    // Snapshots (every 4 iterations) reached the render result while it
    // ran, not only the last image.
    let filled = c["filled"].as_u64().unwrap();
    assert!(filled >= 3, "{filled} images shown in 6 s of snapshots");
    let image = channels(&dir.join("cancel-image.exr"));
    let kept = channels(&dir.join("kept/cancel/render.exr"));
    assert!(
        image["R"] == kept["R"],
        "the stopped render's image is not its last"
    );
    let mean = image["R"].iter().map(|&x| x as f64).sum::<f64>() / image["R"].len() as f64;
    assert!(mean > 0.01, "a black image");
    assert_eq!(tagged(&tag), Vec::<String>::new(), "left running");

    // A scene the renderer refuses: its own words in Blender's reports.
    let b = case(&dir, "bad-scene", &tag);
    let errors = reports_of(&b, "ERROR");
    assert!(
        errors.iter().any(|e| e.starts_with("sppm: ")
            && e.contains("emission")
            && e.contains("more than the 1e20")),
        "{b}"
    );
    // A binary that is not there.
    let n = case(&dir, "no-binary", &tag);
    let errors = reports_of(&n, "ERROR");
    assert!(
        errors
            .iter()
            .any(|e| e.contains("no-such-sppm") && e.contains("not an executable")),
        "{n}"
    );
    // Workers that cannot be reached: the renderer's words.
    let u = case(&dir, "unreachable", &tag);
    let errors = reports_of(&u, "ERROR");
    assert!(
        errors
            .iter()
            .any(|e| e.starts_with("sppm: worker 127.0.0.1:9: cannot connect")),
        "{u}"
    );
    assert_eq!(tagged(&tag), Vec::<String>::new(), "left running");
}

/// The add-on's own unit tests (its command line and its reading of the
/// renderer's progress lines), which need no Blender.
#[test]
fn the_add_ons_command_line_and_progress_lines() {
    let o = Command::new("python3")
        .args(["-m", "unittest", "-v", "blender/tests/test_command.py"])
        .current_dir(procs::repo())
        .output()
        .expect("run python3");
    assert!(o.status.success(), "{}", procs::stderr(&o));
}
