//! The real binaries: built once per test run (so `cargo test` alone is
//! enough), found in the test's own target folder, run as child processes.

use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::OnceLock;

/// `target/<profile>` of the running test executable.
fn profile_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    // target/<profile>/deps/<test>-<hash>
    exe.parent()
        .and_then(|d| d.parent())
        .expect("target dir")
        .to_path_buf()
}

/// Builds `sppm` and `sppm-worker` with the test's own profile (a no-op
/// when they are up to date) and returns the folder that holds them.
///
/// The build runs without the variables cargo sets for a running test
/// (`CARGO_MANIFEST_DIR`, `CARGO_PKG_*`, ...): some build scripts (ring's)
/// rerun when one of them changes, and then everything above them is
/// compiled again, for the binaries and again for the next `cargo test`:
/// 3 to 5 minutes each time.
pub fn bin_dir() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = profile_dir();
        let profile = dir.file_name().unwrap().to_string_lossy().to_string();
        let profile = if profile == "debug" {
            "dev".to_string()
        } else {
            profile
        };
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.toml");
        let mut build = Command::new(cargo);
        for (k, _) in std::env::vars_os() {
            let k = k.to_string_lossy();
            let set_for_tests = k == "OUT_DIR"
                || k.starts_with("CARGO_PKG_")
                || [
                    "CARGO_MANIFEST_DIR",
                    "CARGO_MANIFEST_PATH",
                    "CARGO_CRATE_NAME",
                    "CARGO_BIN_NAME",
                    "CARGO_PRIMARY_PACKAGE",
                    "CARGO_TARGET_TMPDIR",
                    "CARGO_RUSTC_CURRENT_DIR",
                ]
                .contains(&k.as_ref());
            if set_for_tests {
                build.env_remove(k.as_ref());
            }
        }
        let status = build
            .args([
                "build",
                "--quiet",
                "--bins",
                "--profile",
                &profile,
                "--manifest-path",
                manifest,
            ])
            .args(["-p", "sppm-worker", "-p", "sppm-coordinator"])
            .status()
            .expect("run cargo build");
        assert!(status.success(), "cargo build of the binaries failed");
        dir
    })
}

/// `sppm`, with no `SPPM_WORKER` from the environment: a stray one would
/// make every test spawn another worker binary than the one built here.
pub fn sppm() -> Command {
    let mut c = Command::new(bin_dir().join("sppm"));
    c.env_remove("SPPM_WORKER");
    c
}

/// One worker's line of a render's summary, parsed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct WorkerCounts {
    pub jobs: u64,
    pub failed: u64,
    pub late: u64,
    pub dropped: u64,
    pub backups: u64,
}

/// The counts of worker `addr` in `stdout`'s summary
/// ("  worker ADDR: N jobs, R M photons/s of its own time, F failed, L late,
/// D dropped, B backups"); `None` if the summary has no such line.
pub fn worker_counts(stdout: &str, addr: &str) -> Option<WorkerCounts> {
    let line = stdout
        .lines()
        .find_map(|l| l.trim().strip_prefix(&format!("worker {addr}: ")))?;
    let count = |what: &str| -> Option<u64> {
        line.split(", ")
            .find_map(|part| part.strip_suffix(&format!(" {what}")))
            .and_then(|n| n.trim().parse().ok())
    };
    Some(WorkerCounts {
        jobs: count("jobs")?,
        failed: count("failed")?,
        late: count("late")?,
        dropped: count("dropped")?,
        backups: count("backups")?,
    })
}

pub fn sppm_worker() -> Command {
    Command::new(bin_dir().join("sppm-worker"))
}

/// Runs `sppm render SCENE --out OUT --quiet ARGS`, asserts that it
/// succeeded, and returns its standard output (the summary).
pub fn render(scene: &std::path::Path, out: &std::path::Path, args: &[&str]) -> String {
    let o = render_output(scene, out, args);
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// [`render`]'s process output, both streams (what it said on stderr).
pub fn render_output(
    scene: &std::path::Path,
    out: &std::path::Path,
    args: &[&str],
) -> std::process::Output {
    let o = sppm()
        .arg("render")
        .arg(scene)
        .arg("--out")
        .arg(out)
        .arg("--quiet")
        .args(args)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "sppm failed ({}): {}",
        out.display(),
        stderr(&o)
    );
    o
}

/// The cornell-box scene shipped in `scenes/`.
pub fn cornell() -> PathBuf {
    repo().join("scenes/cornell-box/scene.gltf")
}

pub fn repo() -> PathBuf {
    PathBuf::from(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
}

/// A fresh scratch folder under the target folder.
pub fn scratch(name: &str) -> PathBuf {
    let d = scratch_dir(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Where [`scratch`] puts the folder `name`, as it is (not emptied).
pub fn scratch_dir(name: &str) -> PathBuf {
    profile_dir().join("test-scratch").join(name)
}

/// Standard error as text, for messages.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A worker started by hand; killed when dropped.
pub struct Worker {
    pub child: std::process::Child,
    pub addr: String,
}

impl Worker {
    /// Starts `sppm-worker --listen 127.0.0.1:0` and reads the address it
    /// prints on its first line.
    pub fn start(extra: &[&str]) -> Worker {
        let mut cmd = sppm_worker();
        cmd.args(["--listen", "127.0.0.1:0"]).args(extra);
        Worker::spawn(cmd)
    }

    /// Starts `cmd`, an `sppm-worker` command that listens, and reads the
    /// address it prints on its first line.
    pub fn spawn(mut cmd: Command) -> Worker {
        use std::io::BufRead;
        let mut child = cmd
            .stdout(std::process::Stdio::piped())
            .spawn()
            .expect("start sppm-worker");
        let mut line = String::new();
        std::io::BufReader::new(child.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        Worker {
            child,
            addr: line.trim().to_string(),
        }
    }
}

impl Drop for Worker {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Children killed (and waited for) when dropped: when the test ends,
/// however it ends.
pub struct Killed(pub Vec<std::process::Child>);

impl Drop for Killed {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

/// The rest of the first line of `child`'s standard error that starts
/// with `prefix` (where a server says it listens). A thread goes on
/// reading the rest, so that the child never writes into a closed pipe.
pub fn said(child: &mut std::process::Child, prefix: &str) -> String {
    use std::io::BufRead;
    let stderr = child.stderr.take().expect("standard error piped");
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    std::thread::spawn(move || {
        for line in std::io::BufReader::new(stderr)
            .lines()
            .map_while(Result::ok)
        {
            let _ = tx.send(line);
        }
    });
    let wait = std::time::Duration::from_secs(60);
    loop {
        let line = rx
            .recv_timeout(wait)
            .unwrap_or_else(|e| panic!("no line {prefix:?} on standard error ({e})"));
        if let Some(rest) = line.strip_prefix(prefix) {
            return rest.trim().to_string();
        }
    }
}
