//! What a render writes, checked before it starts against what it reads
//! and against itself: `--checkpoint` equal to `--out` let the image
//! overwrite the checkpoint, and equal to the scene overwrote the scene
//! with checkpoint bytes (issue 45). Paths are compared as the files they
//! name (symbolic links, `.` and `..` resolved; a hard link to the same
//! file counts too), so `./a/../x.exr` is `x.exr`.

use super::RenderError;
use crate::cli::{Integrator, KernelArg, RenderArgs};
use std::path::{Component, Path, PathBuf};

/// Every file the render writes, each with what writes it: the image, its
/// preview, the error estimate's files (SPPM and PPM with the smooth
/// kernel) and the checkpoint.
pub fn outputs(args: &RenderArgs) -> Vec<(String, PathBuf)> {
    let out = &args.out;
    let mut files = vec![
        ("--out".to_string(), out.clone()),
        (
            "the PNG preview of --out".to_string(),
            crate::output::preview_path(out),
        ),
    ];
    let progressive = matches!(args.integrator, Integrator::Sppm | Integrator::Ppm);
    if progressive && args.progressive.kernel != KernelArg::Disk {
        for p in super::progressive::error_file_names(out) {
            files.push(("the error estimate beside --out".to_string(), p));
        }
    }
    if let Some(c) = &args.progressive.checkpoint {
        files.push(("--checkpoint".to_string(), c.clone()));
    }
    for a in super::aovs::asked(args) {
        files.push((
            format!("the {a:?} guide beside --out (--aovs)").to_lowercase(),
            super::aovs::file_name(out, a),
        ));
    }
    files
}

/// Every file the render reads: the scene and the files it names, the
/// checkpoint it resumes from, the TLS files.
pub fn inputs(args: &RenderArgs, scene_files: &[PathBuf]) -> Vec<(String, PathBuf)> {
    let mut files: Vec<(String, PathBuf)> = scene_files
        .iter()
        .enumerate()
        .map(|(i, p)| {
            let what = if i == 0 {
                "the scene"
            } else {
                "a file of the scene"
            };
            (what.to_string(), p.clone())
        })
        .collect();
    if let Some(r) = &args.progressive.resume {
        files.push(("--resume".to_string(), r.clone()));
    }
    let c = &args.cluster;
    for (flag, p) in [
        ("--tls-ca", &c.tls_ca),
        ("--tls-cert", &c.tls_cert),
        ("--tls-key", &c.tls_key),
    ] {
        if let Some(p) = p {
            files.push((flag.to_string(), p.clone()));
        }
    }
    files
}

/// `Err` naming both roles if an output is another output, or an input
/// (but `--checkpoint` may be `--resume`: a render carries on in its own
/// checkpoint).
pub fn check(
    outputs: &[(String, PathBuf)],
    inputs: &[(String, PathBuf)],
) -> Result<(), RenderError> {
    let key = |p: &Path| (resolved(p), identity(p));
    let outs: Vec<_> = outputs.iter().map(|(w, p)| (w, p, key(p))).collect();
    let ins: Vec<_> = inputs.iter().map(|(w, p)| (w, p, key(p))).collect();
    let same = |a: &(PathBuf, Option<(u64, u64)>), b: &(PathBuf, Option<(u64, u64)>)| {
        a.0 == b.0 || (a.1.is_some() && a.1 == b.1)
    };
    for (i, (what, path, k)) in outs.iter().enumerate() {
        for (other, other_path, ok) in &outs[..i] {
            if same(k, ok) {
                return Err(RenderError::Usage(format!(
                    "{what} {} is also {other} ({}): one file would overwrite the other; give another path",
                    path.display(),
                    other_path.display()
                )));
            }
        }
        for (input, input_path, ik) in &ins {
            let resumed = what.as_str() == "--checkpoint" && input.as_str() == "--resume";
            if !resumed && same(k, ik) {
                return Err(RenderError::Usage(format!(
                    "{what} {} is also {input} ({}): the render would overwrite it; give another path",
                    path.display(),
                    input_path.display()
                )));
            }
        }
    }
    Ok(())
}

/// `p` absolute, its longest existing ancestor canonical (symbolic links
/// followed) and the rest with `.` and `..` taken lexically.
fn resolved(p: &Path) -> PathBuf {
    let absolute = std::env::current_dir().map_or_else(|_| p.to_path_buf(), |d| d.join(p));
    let mut existing = absolute.as_path();
    let mut rest: Vec<Component> = Vec::new();
    let base = loop {
        if let Ok(c) = existing.canonicalize() {
            break c;
        }
        match (existing.parent(), existing.components().next_back()) {
            (Some(parent), Some(last)) => {
                rest.push(last);
                existing = parent;
            }
            _ => break existing.to_path_buf(),
        }
    };
    let mut out = base;
    for c in rest.into_iter().rev() {
        match c {
            Component::CurDir => {}
            Component::ParentDir => {
                out.pop();
            }
            c => out.push(c),
        }
    }
    out
}

/// The (device, inode) of an existing file: two names of one file.
fn identity(p: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(p).ok().map(|m| (m.dev(), m.ino()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn named(list: &[(&str, &str)]) -> Vec<(String, PathBuf)> {
        list.iter()
            .map(|(w, p)| (w.to_string(), PathBuf::from(p)))
            .collect()
    }

    #[test]
    fn paths_are_compared_as_the_files_they_name() {
        let dir = std::env::temp_dir().join(format!("sppm-paths-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("a")).unwrap();
        let scene = dir.join("scene.gltf");
        std::fs::write(&scene, b"{}").unwrap();
        let d = dir.display();
        let ins = named(&[("the scene", scene.to_str().unwrap())]);
        let out = format!("{d}/x.exr");
        let dotted = format!("{d}/a/../x.exr");
        let e = check(&named(&[("--out", &out), ("--checkpoint", &dotted)]), &ins);
        assert!(
            e.unwrap_err().to_string().contains("--checkpoint"),
            "an output named twice"
        );
        let over = format!("{d}/./scene.gltf");
        let e = check(&named(&[("--checkpoint", &over)]), &ins).unwrap_err();
        assert!(e.to_string().contains("is also the scene"), "{e}");
        // A new folder: nothing exists yet, and still the same file.
        let e = check(
            &named(&[
                ("--out", &format!("{d}/new/y.exr")),
                ("--checkpoint", &format!("{d}/new/../new/y.exr")),
            ]),
            &ins,
        );
        assert!(e.is_err());
        std::fs::hard_link(&scene, dir.join("linked.gltf")).unwrap();
        let linked = format!("{d}/linked.gltf");
        assert!(check(&named(&[("--out", &linked)]), &ins).is_err());
        // Resuming from the checkpoint it goes on writing is fine.
        let ck = format!("{d}/ck.ckpt");
        let ins2 = named(&[("--resume", &ck)]);
        assert!(check(&named(&[("--out", &out), ("--checkpoint", &ck)]), &ins2).is_ok());
        assert!(check(&named(&[("--out", &ck)]), &ins2).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
