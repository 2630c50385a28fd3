//! Running `sppm render` on a scene that must be refused, and checking the
//! refusal: one line, naming the file and what is wrong, no panic, no image.

use crate::gltf::{Mesh, document, lambert};
use crate::procs;
use serde_json::Value;
use std::path::Path;

/// One triangle in front of the camera, lit by itself.
pub fn triangle_scene() -> Value {
    document(
        &[Mesh {
            triangles: vec![[[-1.0, -1.0, -3.0], [1.0, -1.0, -3.0], [0.0, 1.0, -3.0]]],
            material: lambert([0.5; 3], [1.0; 3]),
        }],
        Some(([0.0, 0.0, 0.0], 0.8)),
    )
}

/// Runs `sppm render` on `scene` and returns (exit success, stderr).
pub fn run(scene: &Path, out: &Path, extra: &[&str]) -> (bool, String) {
    let o = small_render(scene, out, extra).output().unwrap();
    (o.status.success(), procs::stderr(&o))
}

/// `sppm render` of `scene` at 16 x 16, quiet, on one worker, with the
/// integrator's own defaults otherwise.
pub fn small_render(scene: &Path, out: &Path, extra: &[&str]) -> std::process::Command {
    let mut c = procs::sppm();
    c.arg("render")
        .arg(scene)
        .arg("--out")
        .arg(out)
        .args([
            "--quiet",
            "--width",
            "16",
            "--height",
            "16",
            "--workers",
            "1",
        ])
        .args(extra);
    c
}

/// Renders `scene` and checks the refusal: one line starting `error: `,
/// naming the scene's file and saying `needle`, no panic, no image.
pub fn assert_clear_error(scene: &Path, needle: &str) {
    let out = scene.with_extension("exr");
    let (ok, err) = run(scene, &out, &[]);
    assert!(
        !ok,
        "{} rendered, but should have been refused",
        scene.display()
    );
    assert!(
        !err.contains("panicked"),
        "panic on {}: {err}",
        scene.display()
    );
    let lines: Vec<&str> = err.lines().collect();
    assert_eq!(lines.len(), 1, "expected one line, got: {err}");
    let line = lines[0];
    assert!(line.starts_with("error: "), "{line}");
    let name = scene.display().to_string();
    assert!(
        line.contains(&name),
        "the message does not name {name}: {line}"
    );
    assert!(
        line.contains(needle),
        "the message does not say {needle:?}: {line}"
    );
    assert!(!out.exists(), "an image was written for a refused scene");
}
