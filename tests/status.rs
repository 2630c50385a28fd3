//! `sppm render --status ADDR`: the live status page of a real render,
//! opened in headless Chromium (Debian's `chromium` and `chromium-driver`,
//! which `.ci/run` installs) and driven over WebDriver. The page must show
//! two snapshots whose decoded pixels differ, both workers in its table and
//! an error curve with points; its screenshot is kept in `out/` (a CI
//! artifact). The JSON and the token rule are checked beside it.

use base64::Engine;
use serde_json::{Value, json};
use sppm_tests::fault;
use sppm_tests::procs::{self, Killed};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// One HTTP call with curl: the body parsed as JSON.
fn call(method: &str, url: &str, body: Option<&Value>) -> Value {
    let mut c = Command::new("curl");
    c.args(["-sS", "--max-time", "60", "-X", method, url]);
    if let Some(b) = body {
        c.args([
            "-H",
            "Content-Type: application/json",
            "--data-binary",
            &b.to_string(),
        ]);
    }
    let o = c
        .output()
        .expect("run curl (apt-get install curl; .ci/run does)");
    assert!(
        o.status.success(),
        "curl {method} {url}: {}",
        procs::stderr(&o)
    );
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| {
        panic!(
            "{method} {url}: not JSON ({e}): {}",
            String::from_utf8_lossy(&o.stdout)
        )
    })
}

/// What the page shows, read in the browser.
const READ_PAGE: &str = r##"
const img = document.getElementById("image");
return {
  snapshot: Number(img.dataset.snapshot || 0),
  checksum: img.dataset.checksum || null,
  loaded: img.complete && img.naturalWidth > 0,
  workers: [...document.querySelectorAll("#workers tbody tr")].map((r) => r.dataset.addr),
  states: [...document.querySelectorAll("#workers tbody tr")].map((r) => r.children[1].textContent),
  points: Number(document.getElementById("curve").dataset.points),
  iterations: document.getElementById("iterations").textContent,
};
"##;

#[test]
fn the_status_page_shows_the_render_converging_in_chromium() {
    let dir = procs::scratch("status");
    let settings = [
        "--width",
        "96",
        "--height",
        "72",
        "--iterations",
        "100000",
        "--photons-per-iteration",
        "20000",
        "--seed",
        "3",
        "--workers",
        "2",
    ];
    let mut render = fault::start_with(
        &dir.join("status.exr"),
        &settings,
        &["--status", "127.0.0.1:0"],
    );
    let page = procs::said(&mut render, "sppm: status page on ");
    let _render = Killed(vec![render]);

    // The JSON the page reads.
    let t0 = Instant::now();
    let s = loop {
        let s = call("GET", &format!("{page}status.json"), None);
        if s["snapshot"].as_u64() >= Some(1)
            && s["workers"].as_array().is_some_and(|w| w.len() == 2)
        {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no snapshot in a minute: {s}"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    assert_eq!(s["integrator"], "sppm");
    assert_eq!(
        (s["width"].as_u64(), s["height"].as_u64()),
        (Some(96), Some(72))
    );
    assert!(s["photons_per_second"].as_f64().unwrap() > 0.0);
    assert!(
        s["eta_seconds"].as_f64().is_some(),
        "iterations give an ETA: {s}"
    );

    // Chromium, through chromedriver.
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let driver = Command::new("chromedriver")
        .arg(format!("--port={port}"))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("run chromedriver (apt-get install chromium chromium-driver; .ci/run does)");
    let _driver = Killed(vec![driver]);
    let wd = format!("http://127.0.0.1:{port}");
    let t0 = Instant::now();
    while Command::new("curl")
        .args(["-sf", &format!("{wd}/status")])
        .output()
        .map(|o| !o.status.success())
        .unwrap_or(true)
    {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "chromedriver did not come up"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    let args = [
        "--headless",
        "--no-sandbox",
        "--disable-gpu",
        "--disable-background-networking",
        "--window-size=1100,1500",
    ];
    let session = call(
        "POST",
        &format!("{wd}/session"),
        Some(&json!({
            "capabilities": {"alwaysMatch": {"browserName": "chrome", "goog:chromeOptions": {"binary": "/usr/bin/chromium", "args": args}}}
        })),
    );
    let id = session["value"]["sessionId"]
        .as_str()
        .unwrap_or_else(|| panic!("no session: {session}"))
        .to_string();
    let s = format!("{wd}/session/{id}");
    call("POST", &format!("{s}/url"), Some(&json!({"url": page})));
    let read = || {
        call(
            "POST",
            &format!("{s}/execute/sync"),
            Some(&json!({"script": READ_PAGE, "args": []})),
        )["value"]
            .clone()
    };

    // Two snapshots, as the browser decoded them.
    let wait_for = |what: &str, ok: &dyn Fn(&Value) -> bool| {
        let t0 = Instant::now();
        loop {
            let v = read();
            if ok(&v) {
                return v;
            }
            assert!(
                t0.elapsed() < Duration::from_secs(90),
                "the page never showed {what}: {v}"
            );
            std::thread::sleep(Duration::from_millis(200));
        }
    };
    let shown = |v: &Value| v["checksum"].is_string() && v["loaded"] == true;
    let first = wait_for("a snapshot", &|v| {
        shown(v) && v["snapshot"].as_u64() >= Some(1)
    });
    let n = first["snapshot"].as_u64().unwrap();
    // A later snapshot whose pixels differ. (The server keeps only the
    // last image: the page's first load may already hold the next
    // snapshot's pixels, so the one after it may look the same.)
    let second = wait_for("a later snapshot with other pixels", &|v| {
        shown(v) && v["snapshot"].as_u64() > Some(n) && v["checksum"] != first["checksum"]
    });
    assert!(second["snapshot"].as_u64() > Some(n));
    let v = wait_for("a curve", &|v| v["points"].as_u64() >= Some(2));
    let workers: Vec<&str> = v["workers"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w.as_str().unwrap())
        .collect();
    assert_eq!(workers.len(), 2, "the workers table: {v}");
    assert_eq!(v["states"], json!(["rendering", "rendering"]), "{v}");
    assert!(
        workers.iter().all(|w| w.starts_with("127.0.0.1:")),
        "{workers:?}"
    );

    // The screenshot, kept.
    let shot = call("GET", &format!("{s}/screenshot"), None);
    let png = base64::engine::general_purpose::STANDARD
        .decode(shot["value"].as_str().unwrap())
        .unwrap();
    assert_eq!(&png[1..4], b"PNG");
    let out = procs::repo().join("out");
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("status-page.png"), &png).unwrap();
    call("DELETE", &s, None);
}

/// Off loopback the page needs --token; a request without it is refused,
/// with it served.
#[test]
fn the_status_page_off_loopback_needs_the_token() {
    let dir = procs::scratch("status-token");
    let o = fault::start(
        &dir.join("x.exr"),
        &["--status", "0.0.0.0:0", "--workers", "1"],
    )
    .wait_with_output()
    .unwrap();
    assert!(!o.status.success());
    assert!(
        procs::stderr(&o).contains("--status 0.0.0.0:0 would show the render"),
        "{}",
        procs::stderr(&o)
    );

    let settings = [
        "--width",
        "32",
        "--height",
        "24",
        "--iterations",
        "100000",
        "--photons-per-iteration",
        "5000",
        "--workers",
        "1",
    ];
    let mut render = fault::start_with(
        &dir.join("t.exr"),
        &settings,
        &["--status", "0.0.0.0:0", "--token", "s3cret"],
    );
    let page = procs::said(&mut render, "sppm: status page on ");
    let _render = Killed(vec![render]);
    let port = page
        .trim_end_matches('/')
        .rsplit(':')
        .next()
        .unwrap()
        .to_string();
    let url = format!("http://127.0.0.1:{port}/status.json");
    let code = |extra: &[&str], url: &str| {
        let o = Command::new("curl")
            .args(["-s", "-o", "/dev/null", "-w", "%{http_code}"])
            .args(extra)
            .arg(url)
            .output()
            .unwrap();
        String::from_utf8(o.stdout).unwrap()
    };
    assert_eq!(code(&[], &url), "401");
    assert_eq!(code(&[], &format!("{url}?token=wrong")), "401");
    assert_eq!(code(&[], &format!("{url}?token=s3cret")), "200");
    assert_eq!(code(&["-H", "Authorization: Bearer s3cret"], &url), "200");
}
