//! The bytes of a handful of fixed renders, pinned: a change that is meant
//! to leave the numerics alone (a redesign, a move of code) must leave
//! these hashes alone too. A change that is meant to alter the image (new
//! sampling, new sums) updates the table in the same commit and says why.
//!
//! Each render is small (32 x 32) so the whole table costs seconds. The
//! hashes are blake3 of the EXR files as written (the image, and for the
//! smooth kernel the error bound beside it). Renders that must agree by
//! design (1 and 2 workers, a resumed render and an uninterrupted one)
//! share one expected hash.

use sppm_tests::procs;
use std::path::Path;

fn hash(p: &Path) -> String {
    let bytes = std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    blake3::hash(&bytes).to_hex()[..16].to_string()
}

const SIZE: [&str; 4] = ["--width", "32", "--height", "32"];

/// (name, scene, flags, files beside OUT to hash).
type Render = (
    &'static str,
    std::path::PathBuf,
    Vec<String>,
    &'static [&'static str],
);

fn renders() -> Vec<Render> {
    let cornell = procs::cornell();
    let caustic = procs::repo().join("scenes/caustic/scene.gltf");
    let sppm = ["--integrator", "sppm", "--iterations", "4", "--seed", "3"];
    // The default 16 strata a pixel at 32 x 32: 128 x 128 regions.
    let ppm = ["--integrator", "ppm", "--iterations", "4", "--seed", "3"];
    let pm = [
        "--integrator",
        "pm",
        "--spp",
        "1",
        "--global-photons",
        "4000",
        "--caustic-photons",
        "1000",
        "--photon-batch",
        "1000",
        "--final-gather",
        "4",
        "--irradiance-cache",
        "0.3",
        "--tile-size",
        "8",
        "--seed",
        "4",
    ];
    let pt = [
        "--integrator",
        "pt",
        "--spp",
        "4",
        "--seed",
        "5",
        "--tile-size",
        "8",
    ];
    let both: &[&str] = &["exr", "error.exr"];
    let image: &[&str] = &["exr"];
    let with = |a: &[&str], b: &[&str]| -> Vec<String> {
        [a, b, &SIZE[..]]
            .concat()
            .iter()
            .map(|s| s.to_string())
            .collect()
    };
    vec![
        (
            "sppm-1",
            cornell.clone(),
            with(&sppm, &["--workers", "1"]),
            both,
        ),
        (
            "sppm-2",
            cornell.clone(),
            with(&sppm, &["--workers", "2"]),
            both,
        ),
        // The photon sums are exact integers: 4 and 16 workers with other
        // batch sizes (11 and 28 jobs an iteration, so every worker traces
        // some) make sppm-1's bytes.
        (
            "sppm-4",
            cornell.clone(),
            with(&sppm, &["--workers", "4", "--photon-batch", "100"]),
            both,
        ),
        (
            "sppm-16",
            cornell.clone(),
            with(&sppm, &["--workers", "16", "--photon-batch", "37"]),
            both,
        ),
        // Partials added up on the way: 16 workers under one root (the
        // coordinator takes one partial; relays of 4, three deep), and 7 in
        // a tree three deep (fan-in 2).
        (
            "sppm-16-tree",
            cornell.clone(),
            with(
                &sppm,
                &[
                    "--workers",
                    "16",
                    "--photon-batch",
                    "37",
                    "--fan-in",
                    "4",
                    "--coordinator-fan-in",
                    "1",
                ],
            ),
            both,
        ),
        (
            "sppm-7-tree",
            cornell.clone(),
            with(
                &sppm,
                &["--workers", "7", "--photon-batch", "100", "--fan-in", "2"],
            ),
            both,
        ),
        // Big iterations (numerics 3): 16 times the photons, so 16 steps
        // of the radius reduction and 16 eye rays a pixel, 2 of them
        // leaving a visible point; the divided camera pass makes the same.
        (
            "sppm-big-1",
            cornell.clone(),
            with(
                &sppm,
                &[
                    "--workers",
                    "1",
                    "--photons-per-iteration",
                    "16384",
                    "--eye-points",
                    "2",
                ],
            ),
            both,
        ),
        (
            "sppm-big-2",
            cornell.clone(),
            with(
                &sppm,
                &[
                    "--workers",
                    "2",
                    "--photons-per-iteration",
                    "16384",
                    "--eye-points",
                    "2",
                    "--camera-pass",
                    "divided",
                ],
            ),
            both,
        ),
        (
            "ppm-1",
            cornell.clone(),
            with(&ppm, &["--workers", "1"]),
            both,
        ),
        (
            "ppm-2",
            cornell.clone(),
            with(&ppm, &["--workers", "2", "--photon-batch", "1000"]),
            both,
        ),
        (
            "ppm-1-one-sample",
            cornell.clone(),
            with(&ppm, &["--workers", "1", "--ppm-samples", "1"]),
            both,
        ),
        (
            "sppm-caustic-disk-2",
            caustic.clone(),
            with(
                &[
                    "--integrator",
                    "sppm",
                    "--iterations",
                    "3",
                    "--kernel",
                    "disk",
                    "--photon-batch",
                    "300",
                ],
                &[
                    "--workers",
                    "2",
                    "--aperture",
                    "0.01",
                    "--focus-distance",
                    "3",
                ],
            ),
            image,
        ),
        (
            "pm-1",
            cornell.clone(),
            with(&pm, &["--workers", "1"]),
            image,
        ),
        (
            "pm-2",
            cornell.clone(),
            with(&pm, &["--workers", "2"]),
            image,
        ),
        (
            "pt-1",
            caustic.clone(),
            with(&pt, &["--workers", "1"]),
            image,
        ),
        (
            "pt-2",
            caustic.clone(),
            with(&pt, &["--workers", "2"]),
            image,
        ),
    ]
}

/// The pinned hashes, by render name and file; 1, 2, 4, 7 and 16 workers
/// agree, with and without the aggregation tree.
/// Since a light's edge, seen straight or along mirrors and glass, takes
/// `--edge-paths` (64; PPM's 16 strata 4 each) and more eye rays a pixel
/// share its chains with the specular paths (numerics 5; before: sppm
/// acd117c8 / 1fc2c732, big iterations a7f60bc9 / fb7818f7, ppm 9983ca02
/// / 63a834fe, one sample 9a722873 / c4f5b021).
/// SPPM and PPM with one stratum since a pixel that sees the light
/// straight averages the emission seen straight over the 8 eye rays of
/// `--specular-paths` too (numerics 4; before: sppm 9246ece5 / 6e533f3b,
/// big iterations 9c07bcbc / 2884d93b, one sample 89f983bb / 9059daa4;
/// PPM's 16 strata take one ray each, and the caustic disk's light is not
/// seen at 32 x 32, so theirs did not change).
/// The error images since the noise term's t quantile takes each pixel's
/// own degrees of freedom (numerics 2; before: sppm dc56c1fe, ppm
/// 273b7534, one sample 860ad506; the images themselves unchanged).
/// SPPM and PPM with one stratum since a pixel that sees a mirror or glass
/// averages the emission seen along them over 8 eye rays
/// (`--specular-paths`; before: sppm 951ecea8 / 20267756, one sample
/// bcbc6f68 / 0ff3c69a; PPM's 16 strata take one ray each, and the
/// caustic disk render's 3 iterations at 32 x 32 see the small light
/// along no delta chain, so theirs did not change).
/// Before that, since the camera samples come from each pixel's Sobol
/// sequences (before, with independent ones: sppm 1984a73c / 75da13fb,
/// ppm 54132147 / c4f32c92, one sample 019a79db / 0656823e, caustic disk
/// 3cf1649a; and before each region's initial radius was 4 of its
/// footprints: sppm 4583d06e / fac316d4, ppm 4d0ca249 / 3f3d2ff1, one
/// sample fa423ce3 / b4c9fe86, caustic disk 3676e83a).
const EXPECTED: &[(&str, &str, &str)] = &[
    ("sppm-1", "exr", "a6d244bd34bc4aab"),
    ("sppm-1", "error.exr", "97e6d55b2552d293"),
    ("sppm-2", "exr", "a6d244bd34bc4aab"),
    ("sppm-2", "error.exr", "97e6d55b2552d293"),
    ("sppm-4", "exr", "a6d244bd34bc4aab"),
    ("sppm-4", "error.exr", "97e6d55b2552d293"),
    ("sppm-16", "exr", "a6d244bd34bc4aab"),
    ("sppm-16", "error.exr", "97e6d55b2552d293"),
    ("sppm-16-tree", "exr", "a6d244bd34bc4aab"),
    ("sppm-16-tree", "error.exr", "97e6d55b2552d293"),
    ("sppm-7-tree", "exr", "a6d244bd34bc4aab"),
    ("sppm-7-tree", "error.exr", "97e6d55b2552d293"),
    ("sppm-big-1", "exr", "39aa135560190056"),
    ("sppm-big-1", "error.exr", "6f01cf9ca564b21f"),
    ("sppm-big-2", "exr", "39aa135560190056"),
    ("sppm-big-2", "error.exr", "6f01cf9ca564b21f"),
    // PPM's direct light along new eye rays, and 16 strata a pixel
    // (before: one eye ray a pixel for everything, 885e2655 / 2fcccff2).
    ("ppm-1", "exr", "24a66a11bbb84bf8"),
    ("ppm-1", "error.exr", "f710ecde52cbdaab"),
    ("ppm-2", "exr", "24a66a11bbb84bf8"),
    ("ppm-2", "error.exr", "f710ecde52cbdaab"),
    ("ppm-1-one-sample", "exr", "44127c90167de9b9"),
    ("ppm-1-one-sample", "error.exr", "aa6a97d2b67e13d3"),
    ("sppm-caustic-disk-2", "exr", "0e31df9bb49d2008"),
    ("pm-1", "exr", "cffbb3b03dfe6882"),
    ("pm-2", "exr", "cffbb3b03dfe6882"),
    ("pt-1", "exr", "164e8dfe6c39cdb6"),
    ("pt-2", "exr", "164e8dfe6c39cdb6"),
    ("resume", "exr", "a6d244bd34bc4aab"),
    ("resume", "error.exr", "97e6d55b2552d293"),
];

/// Each numerics version (`sppm_proto::NUMERICS_VERSION`) with the blake3
/// of the `EXPECTED` table it made (its `{n} {f} {h}` lines), oldest first.
/// A change of the table on purpose adds a line here with the next
/// version, and bumps the constant: a checkpoint or a worker of the older
/// numerics is then refused instead of mixed in.
/// 3: the big iterations' renders joined it (`--radius-photons`,
/// `--eye-rays`, `--eye-points`); the others' bytes did not change.
/// 4: the light's edge gets the specular paths' rays.
/// 5: a light's edge takes the edge paths; more eye rays a pixel share
/// its chains with the specular paths.
const NUMERICS: &[(u32, &str)] = &[
    (1, "5452f9f20675831c"),
    (2, "06514685f21c4ce9"),
    (3, "19ae6c8487aff23f"),
    (4, "1072b3ac38c68a1f"),
    (5, "991ef202fc87dfa7"),
];

/// The table's fingerprint, as `NUMERICS` holds it.
fn table_hash() -> String {
    let lines: String = EXPECTED
        .iter()
        .map(|(n, f, h)| format!("{n} {f} {h}\n"))
        .collect();
    blake3::hash(lines.as_bytes()).to_hex()[..16].to_string()
}

/// The pinned table belongs to the numerics version this build says it
/// computes: the table cannot change without a new version.
#[test]
fn the_table_is_the_numerics_versions() {
    let versions: Vec<u32> = NUMERICS.iter().map(|v| v.0).collect();
    assert!(
        versions.windows(2).all(|w| w[0] < w[1]),
        "NUMERICS: each version once, in order: {versions:?}"
    );
    let (version, hash) = *NUMERICS.last().unwrap();
    assert_eq!(
        (version, hash),
        (sppm_proto::NUMERICS_VERSION, table_hash().as_str()),
        "the golden table is {}; NUMERICS's last line and sppm_proto::NUMERICS_VERSION must be \
         the version that made it (a new table: a new line, the next version)",
        table_hash()
    );
}

#[test]
fn fixed_renders_keep_their_bytes() {
    let dir = procs::scratch("golden");
    let mut got: Vec<(String, String, String)> = Vec::new();
    for (name, scene, flags, files) in renders() {
        let out = dir.join(format!("{name}.exr"));
        let flags: Vec<&str> = flags.iter().map(String::as_str).collect();
        procs::render(&scene, &out, &flags);
        for f in files {
            got.push((
                name.to_string(),
                f.to_string(),
                hash(&out.with_extension(f)),
            ));
        }
    }
    // A resumed render: 2 iterations checkpointed, then resumed to 4 on
    // two workers with another batch size, is the uninterrupted sppm-1.
    let ck = dir.join("resume.ckpt");
    let ck_s = ck.to_str().unwrap();
    let out = dir.join("resume.exr");
    let base = [
        "--integrator",
        "sppm",
        "--seed",
        "3",
        "--width",
        "32",
        "--height",
        "32",
    ];
    procs::render(
        &procs::cornell(),
        &out,
        &[
            &base[..],
            &["--iterations", "2", "--workers", "1", "--checkpoint", ck_s],
        ]
        .concat(),
    );
    procs::render(
        &procs::cornell(),
        &out,
        &[
            &base[..],
            &[
                "--iterations",
                "4",
                "--workers",
                "2",
                "--resume",
                ck_s,
                "--photon-batch",
                "300",
            ],
        ]
        .concat(),
    );
    got.push(("resume".into(), "exr".into(), hash(&out)));
    got.push((
        "resume".into(),
        "error.exr".into(),
        hash(&out.with_extension("error.exr")),
    ));

    let table: String = got
        .iter()
        .map(|(n, f, h)| format!("    (\"{n}\", \"{f}\", \"{h}\"),\n"))
        .collect();
    for (n, f, h) in &got {
        let want = EXPECTED
            .iter()
            .find(|(en, ef, _)| en == n && ef == f)
            .map(|e| e.2);
        assert_eq!(
            want,
            Some(h.as_str()),
            "{n} {f}: the bytes changed; this run's table:\n{table}"
        );
    }
}
