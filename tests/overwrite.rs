//! What a render that succeeds must not destroy (issue 45, class 5): the
//! checkpoint's temporary file was the checkpoint's name with `.tmp` for
//! its extension (a user's `data.tmp` beside `data.ckpt` was overwritten,
//! then removed), a failed checkpoint write left it behind, and
//! `--checkpoint` equal to `--out` or to the scene let one overwrite the
//! other. Output paths are refused before anything is rendered when they
//! name an input or another output, compared as files.

use sppm_tests::procs;
use sppm_tests::refusal::small_render;
use std::path::Path;

fn tmp_files(dir: &Path) -> Vec<String> {
    std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".tmp") && n != "data.tmp")
        .collect()
}

/// A user's `ck/data.tmp` survives `--checkpoint ck/data.ckpt`; a
/// checkpoint that cannot be written (its path is a folder) fails the
/// render by name and leaves no temporary file.
#[test]
fn the_checkpoints_temporary_file_is_nobody_elses() {
    let dir = procs::scratch("overwrite-tmp");
    let ck = dir.join("ck");
    std::fs::create_dir_all(&ck).unwrap();
    let theirs = ck.join("data.tmp");
    std::fs::write(&theirs, b"a user's notes").unwrap();
    let o = small_render(
        &procs::cornell(),
        &dir.join("a.exr"),
        &["--iterations", "3", "--checkpoint-every", "1"],
    )
    .arg("--checkpoint")
    .arg(ck.join("data.ckpt"))
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", procs::stderr(&o));
    assert_eq!(std::fs::read(&theirs).unwrap(), b"a user's notes");
    assert!(ck.join("data.ckpt").is_file());
    assert_eq!(tmp_files(&ck), Vec::<String>::new());

    let folder = ck.join("folder.ckpt");
    std::fs::create_dir_all(&folder).unwrap();
    let o = small_render(
        &procs::cornell(),
        &dir.join("b.exr"),
        &["--iterations", "2"],
    )
    .arg("--checkpoint")
    .arg(&folder)
    .output()
    .unwrap();
    let err = procs::stderr(&o);
    assert!(!o.status.success() && err.contains("folder.ckpt"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(tmp_files(&ck), Vec::<String>::new(), "{err}");
}

/// `--checkpoint` equal to `--out` (also written `./a/../x.exr`), to the
/// preview, to an error file, to the scene or to its buffer; `--out`
/// equal to `--resume`: each refused before rendering, naming both
/// roles, and the file it named is untouched.
#[test]
fn outputs_that_name_an_input_or_each_other_are_refused() {
    let dir = procs::scratch("overwrite-paths");
    let scene_dir = dir.join("scene");
    std::fs::create_dir_all(dir.join("a")).unwrap();
    std::fs::create_dir_all(&scene_dir).unwrap();
    let cornell = procs::cornell();
    for f in std::fs::read_dir(cornell.parent().unwrap()).unwrap() {
        let f = f.unwrap().path();
        if f.extension().is_some_and(|e| e == "gltf" || e == "bin") {
            std::fs::copy(&f, scene_dir.join(f.file_name().unwrap())).unwrap();
        }
    }
    let scene = scene_dir.join("scene.gltf");
    let buffer = std::fs::read_dir(&scene_dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "bin"))
        .expect("the scene's buffer");
    let before = std::fs::read(&scene).unwrap();
    let out = dir.join("x.exr");
    let dotted = dir.join("a/../x.exr");
    let ck = dir.join("old.exr");
    std::fs::write(&ck, b"not a checkpoint").unwrap();
    let cases: Vec<(Vec<&std::ffi::OsStr>, &Path, &str)> = vec![
        (
            vec!["--checkpoint".as_ref(), dotted.as_os_str()],
            &out,
            "--checkpoint",
        ),
        (
            vec![
                "--checkpoint".as_ref(),
                dir.join("x.png").into_os_string().leak(),
            ],
            &out,
            "is also the PNG preview of --out",
        ),
        (
            vec![
                "--checkpoint".as_ref(),
                dir.join("x.error.exr").into_os_string().leak(),
            ],
            &out,
            "is also the error estimate beside --out",
        ),
        (
            vec!["--checkpoint".as_ref(), scene.as_os_str()],
            &out,
            "is also the scene",
        ),
        (
            vec!["--checkpoint".as_ref(), buffer.as_os_str()],
            &out,
            "is also a file of the scene",
        ),
        (vec!["--resume".as_ref(), ck.as_os_str()], &ck, "--out"),
    ];
    for (extra, out, says) in cases {
        let o = small_render(&scene, out, &["--iterations", "1"])
            .args(&extra)
            .output()
            .unwrap();
        let err = procs::stderr(&o);
        assert!(!o.status.success(), "{extra:?} {}: rendered", out.display());
        assert!(
            err.contains(says) && err.lines().count() == 1,
            "{extra:?}: {err}"
        );
        assert!(
            !dir.join("x.exr").exists(),
            "{extra:?}: an image was written"
        );
    }
    assert_eq!(std::fs::read(&scene).unwrap(), before, "the scene changed");
    assert_eq!(std::fs::read(&ck).unwrap(), b"not a checkpoint");
}
