//! `sppm render --metrics ADDR`: the metrics of a real render, fetched with
//! `curl` while it runs and parsed by the Prometheus project's own
//! OpenMetrics parser (Python's `prometheus_client`, Debian's
//! `python3-prometheus-client`, which `.ci/run` installs with curl).

use sppm_tests::fault;
use sppm_tests::procs;
use std::collections::HashMap;
use std::process::Command;

/// The parser, given the text on standard input: every sample as
/// `name{labels}` -> value, in JSON. A text it refuses fails the script.
const PARSE: &str = r#"
import json, sys
from prometheus_client.openmetrics.parser import text_string_to_metric_families
out = {}
for family in text_string_to_metric_families(sys.stdin.read()):
    for s in family.samples:
        labels = ",".join(f'{k}="{v}"' for k, v in sorted(s.labels.items()))
        out[s.name + ("{" + labels + "}" if labels else "")] = s.value
print(json.dumps(out))
"#;

/// `curl` of `url`: the content type and the body.
fn scrape(url: &str) -> (String, String) {
    let o = Command::new("curl")
        .args(["-sS", "--max-time", "10", "-w", "\n%{content_type}", url])
        .output()
        .expect("run curl (apt-get install curl; .ci/run does)");
    assert!(o.status.success(), "curl {url}: {}", procs::stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    let (body, kind) = text.rsplit_once('\n').unwrap();
    (kind.to_string(), body.to_string())
}

/// The samples of `text`, as the OpenMetrics parser reads them.
fn parse(text: &str) -> HashMap<String, f64> {
    use std::io::Write;
    let mut p = Command::new("/usr/bin/python3")
        .args(["-c", PARSE])
        .stdin(std::process::Stdio::piped())
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run /usr/bin/python3");
    p.stdin.take().unwrap().write_all(text.as_bytes()).unwrap();
    let o = p.wait_with_output().unwrap();
    assert!(
        o.status.success(),
        "the OpenMetrics parser refused the text (python3-prometheus-client installed?): {}\n{text}",
        procs::stderr(&o)
    );
    let json: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    json.as_object()
        .unwrap()
        .iter()
        .map(|(k, v)| (k.clone(), v.as_f64().unwrap()))
        .collect()
}

/// Two scrapes a second apart during a render: both parse, the photon and
/// iteration counters grow, the worker is labelled, the error estimate is
/// there; the image is byte for byte the one rendered without metrics.
#[test]
fn metrics_parse_as_openmetrics_and_their_counters_grow() {
    let dir = procs::scratch("metrics");
    let settings = [
        "--width",
        "64",
        "--height",
        "48",
        "--iterations",
        "400",
        "--photons-per-iteration",
        "20000",
        "--seed",
        "5",
        "--workers",
        "1",
    ];
    let plain = dir.join("plain.exr");
    fault::finish(fault::start_with(&plain, &settings, &[]));

    let watched = dir.join("watched.exr");
    let mut coord = fault::start_with(&watched, &settings, &["--metrics", "127.0.0.1:0"]);
    let url = procs::said(&mut coord, "sppm: metrics on ");
    // The first scrape once an iteration is in.
    let t0 = std::time::Instant::now();
    let (kind, first) = loop {
        let (kind, text) = scrape(&url);
        if parse(&text)
            .get("sppm_iterations_total")
            .copied()
            .unwrap_or(0.0)
            >= 2.0
        {
            break (kind, text);
        }
        assert!(
            t0.elapsed().as_secs() < 60,
            "no iteration in a minute:\n{text}"
        );
        std::thread::sleep(std::time::Duration::from_millis(100));
    };
    assert!(kind.starts_with("application/openmetrics-text"), "{kind}");
    std::thread::sleep(std::time::Duration::from_secs(1));
    let (_, second) = scrape(&url);
    let (a, b) = (parse(&first), parse(&second));
    for name in [
        "sppm_photons_merged_total",
        "sppm_iterations_total",
        "sppm_photons_traced_total",
    ] {
        assert!(
            b[name] > a[name],
            "{name} did not grow: {} then {}\n{second}",
            a[name],
            b[name]
        );
    }
    assert_eq!(b["sppm_iterations_target"], 400.0);
    assert_eq!(
        b["sppm_photons_merged_total"],
        b["sppm_iterations_total"] * 20000.0,
        "every iteration merges its photons"
    );
    assert!(b["sppm_photons_traced_total"] >= b["sppm_photons_merged_total"]);
    assert!(b["sppm_photons_per_second"] > 0.0);
    assert!(b["sppm_received_bytes_total"] > a["sppm_received_bytes_total"]);
    assert!(
        b["sppm_error_median"] > 0.0 && b["sppm_error_median"] < 10.0,
        "{second}"
    );
    assert_eq!(b["sppm_workers"], 1.0);
    let jobs: Vec<_> = b
        .keys()
        .filter(|k| k.starts_with("sppm_worker_jobs_total{worker=\"127.0.0.1:"))
        .collect();
    assert_eq!(jobs.len(), 1, "one labelled worker: {second}");
    assert_eq!(b["sppm_finished"], 0.0);

    let o = coord.wait_with_output().unwrap();
    assert!(o.status.success(), "the render with --metrics failed");
    assert_eq!(
        std::fs::read(&watched).unwrap(),
        std::fs::read(&plain).unwrap(),
        "--metrics changed the image"
    );
}

/// `--metrics` on an address that cannot be bound, and with an integrator
/// that has no iterations: refused, named, before any worker starts.
#[test]
fn metrics_flags_that_cannot_work_are_refused_by_name() {
    let dir = procs::scratch("metrics-refused");
    let taken = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    let addr = taken.local_addr().unwrap().to_string();
    for (extra, says) in [
        (
            vec!["--metrics", addr.as_str()],
            format!("--metrics {addr}: "),
        ),
        (
            vec!["--metrics", "127.0.0.1:0", "--integrator", "pt"],
            "--metrics and --status are for --integrator sppm and ppm".to_string(),
        ),
    ] {
        let o = fault::start(&dir.join("x.exr"), &extra)
            .wait_with_output()
            .unwrap();
        assert!(!o.status.success());
        let err = procs::stderr(&o);
        assert!(err.contains(&says), "{extra:?}: {err}");
    }
}
