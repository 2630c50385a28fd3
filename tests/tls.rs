//! TLS between the coordinator and its workers, both ways, and what it
//! refuses: plain HTTP/2, a certificate of another CA, another name.

use sppm_tests::fault::{finish, reference, start};
use sppm_tests::procs::{self, Worker};

/// TLS both ways: workers served over TLS (certificate for "localhost"),
/// the coordinator checking them with `--tls-ca`; its `--listen` service
/// over TLS too, which a worker joins with `--tls-ca`. A coordinator
/// without the CA cannot talk to a TLS worker. Same image as in the clear.
#[test]
fn tls_between_coordinator_and_workers() {
    let dir = procs::scratch("fault-tls");
    let ck = rcgen::generate_simple_self_signed(vec!["localhost".to_string()]).unwrap();
    let (cert, key) = (dir.join("cert.pem"), dir.join("key.pem"));
    std::fs::write(&cert, ck.cert.pem()).unwrap();
    std::fs::write(&key, ck.signing_key.serialize_pem()).unwrap();
    let (c, k) = (cert.to_str().unwrap(), key.to_str().unwrap());
    let expected = reference(&dir);
    let w = Worker::start(&["--token", "t", "--tls-cert", c, "--tls-key", k]);
    let out = dir.join("tls.exr");
    let tls = ["--token", "t", "--tls-ca", c, "--tls-domain", "localhost"];
    finish(start(
        &out,
        &[&["--connect", w.addr.as_str()][..], &tls].concat(),
    ));
    assert_eq!(
        std::fs::read(&out).unwrap(),
        expected,
        "the image over TLS differs"
    );
    // Without the CA the coordinator speaks plain HTTP/2 to a TLS server: refused, named.
    let o = start(
        &dir.join("plain.exr"),
        &["--connect", &w.addr, "--token", "t"],
    )
    .wait_with_output()
    .unwrap();
    assert!(
        !o.status.success() && procs::stderr(&o).contains(&w.addr),
        "{}",
        procs::stderr(&o)
    );
    // A client that skipped verification would pass with a certificate of
    // another CA or for another name: both are refused, as certificates.
    let other = rcgen::generate_simple_self_signed(vec!["localhost".to_string()]).unwrap();
    let other_ca = dir.join("other-ca.pem");
    std::fs::write(&other_ca, other.cert.pem()).unwrap();
    for (ca, domain, why) in [
        // Signed by a key the CA does not hold (rcgen names both alike).
        (other_ca.to_str().unwrap(), "localhost", "BadSignature"),
        (c, "otherhost", "not valid for name"),
    ] {
        let o = start(
            &dir.join("refused.exr"),
            &[
                "--connect",
                &w.addr,
                "--token",
                "t",
                "--tls-ca",
                ca,
                "--tls-domain",
                domain,
            ],
        )
        .wait_with_output()
        .unwrap();
        let err = procs::stderr(&o);
        assert!(
            !o.status.success() && err.contains("invalid peer certificate") && err.contains(why),
            "CA {ca}, domain {domain}: {err}"
        );
    }
    // A worker joins a coordinator that listens over TLS.
    use std::io::BufRead;
    let joined_out = dir.join("joined.exr");
    let mut coord = start(
        &joined_out,
        &[
            &[
                "--workers",
                "0",
                "--listen",
                "127.0.0.1:0",
                "--tls-cert",
                c,
                "--tls-key",
                k,
            ][..],
            &tls,
        ]
        .concat(),
    );
    let stderr = coord.stderr.take().unwrap();
    let mut lines = std::io::BufReader::new(stderr).lines();
    let addr = loop {
        let line = lines.next().expect("coordinator output").unwrap();
        if let Some(a) = line.strip_prefix("sppm: listening for workers on ") {
            break a.trim().to_string();
        }
    };
    let _j = Worker::start(&[
        "--token",
        "t",
        "--tls-cert",
        c,
        "--tls-key",
        k,
        "--join",
        &addr,
        "--tls-ca",
        c,
        "--tls-domain",
        "localhost",
    ]);
    std::thread::spawn(move || lines.for_each(drop));
    let o = coord.wait_with_output().unwrap();
    assert!(o.status.success(), "the TLS join render failed");
    assert_eq!(
        std::fs::read(&joined_out).unwrap(),
        expected,
        "the joined TLS image differs"
    );
}

/// With TLS asked for, an address that says `http://` is refused before
/// anything is sent (the token would go in clear text: before, it did),
/// by the coordinator's `--connect` and by a worker's `--join`; an empty
/// token is refused by both, naming the flag.
#[test]
fn nothing_goes_in_clear_text_under_tls_and_no_token_is_empty() {
    let dir = procs::scratch("tls-downgrade");
    let ca = rcgen::generate_simple_self_signed(vec!["localhost".to_string()]).unwrap();
    let ca_pem = dir.join("ca.pem");
    std::fs::write(&ca_pem, ca.cert.pem()).unwrap();
    let ca_arg = ca_pem.to_str().unwrap();
    // Something listens where the plain address points, to see that
    // nothing comes.
    let listener = std::net::TcpListener::bind("127.0.0.1:0").unwrap();
    listener.set_nonblocking(true).unwrap();
    let plain = format!("http://{}", listener.local_addr().unwrap());
    let o = procs::sppm()
        .args([
            "render",
            "--quiet",
            "--connect",
            &plain,
            "--token",
            "t",
            "--tls-ca",
            ca_arg,
        ])
        .arg(procs::cornell())
        .arg("--out")
        .arg(dir.join("x.exr"))
        .output()
        .unwrap();
    let err = procs::stderr(&o);
    assert!(
        !o.status.success() && err.contains(&plain) && err.contains("clear text"),
        "{err}"
    );
    let o = procs::sppm_worker()
        .args(["--join", &plain, "--tls-ca", ca_arg, "--token", "t"])
        .output()
        .unwrap();
    let err = procs::stderr(&o);
    assert!(!o.status.success() && err.contains("clear text"), "{err}");
    assert!(
        listener.accept().is_err(),
        "a connection reached the plain address"
    );
    // Empty tokens, on both sides.
    let o = procs::sppm()
        .args([
            "render",
            "--quiet",
            "--listen",
            "127.0.0.1:0",
            "--token",
            "",
        ])
        .arg(procs::cornell())
        .arg("--out")
        .arg(dir.join("y.exr"))
        .output()
        .unwrap();
    let err = procs::stderr(&o);
    assert!(!o.status.success() && err.contains("--token"), "{err}");
    let o = procs::sppm_worker().args(["--token", ""]).output().unwrap();
    let err = procs::stderr(&o);
    assert!(!o.status.success() && err.contains("--token"), "{err}");
}

/// A worker on an address others can reach serves only with a token,
/// unless `--open` says that anyone may use it: whoever reaches an open
/// worker can keep it tracing, or have it decode 512 MiB from a few KB.
#[test]
fn a_worker_others_can_reach_needs_a_token_or_open() {
    let o = procs::sppm_worker()
        .args(["--listen", "0.0.0.0:0"])
        .env_remove("SPPM_TOKEN")
        .output()
        .unwrap();
    let err = procs::stderr(&o);
    assert!(
        !o.status.success() && err.contains("0.0.0.0:0") && err.contains("--open"),
        "{err}"
    );
    for extra in [&["--open"][..], &["--token", "t"]] {
        use std::io::BufRead;
        let mut w = procs::sppm_worker()
            .args(["--listen", "0.0.0.0:0"])
            .args(extra)
            .env_remove("SPPM_TOKEN")
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        let mut line = String::new();
        std::io::BufReader::new(w.stdout.take().unwrap())
            .read_line(&mut line)
            .unwrap();
        let _ = w.kill();
        let _ = w.wait();
        assert!(line.starts_with("0.0.0.0:"), "{extra:?}: {line:?}");
    }
}

/// A token is never printed, in whole or in part: with `SPPM_TOKEN`
/// holding two trailing newlines, or `--token` a space, both binaries exit
/// 2 naming where the token came from and what is wrong with it, and the
/// secret is nowhere in their output (clap's message quoted it whole). One
/// trailing newline, as `kubectl create secret --from-file` leaves it, is
/// dropped by both sides alike: a worker given the token so and a
/// coordinator given it plain render together.
#[test]
fn a_token_is_never_printed_and_one_trailing_newline_is_dropped() {
    let dir = procs::scratch("tls-token-printed");
    let secret = "s3cret-never-shown";
    let twice = format!("{secret}\n\n");
    let spaced = format!("{secret} x");
    let o = procs::sppm()
        .args(["render", "--quiet", "--listen", "127.0.0.1:0"])
        .arg(procs::cornell())
        .arg("--out")
        .arg(dir.join("a.exr"))
        .env("SPPM_TOKEN", &twice)
        .output()
        .unwrap();
    let err = procs::stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("SPPM_TOKEN") && err.contains("a line break"),
        "{err}"
    );
    assert!(
        !err.contains("s3cret") && !procs::stdout(&o).contains("s3cret"),
        "{err}"
    );
    let o = procs::sppm_worker()
        .env("SPPM_TOKEN", &twice)
        .output()
        .unwrap();
    let err = procs::stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("SPPM_TOKEN") && !err.contains("s3cret"),
        "{err}"
    );
    let o = procs::sppm_worker()
        .env_remove("SPPM_TOKEN")
        .args(["--token", &spaced])
        .output()
        .unwrap();
    let err = procs::stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(
        err.contains("--token") && err.contains("a space") && !err.contains("s3cret"),
        "{err}"
    );

    let mut worker = procs::sppm_worker();
    worker
        .args(["--listen", "127.0.0.1:0"])
        .env("SPPM_TOKEN", format!("{secret}\n"));
    let w = Worker::spawn(worker);
    let o = procs::sppm()
        .args(["render", "--quiet", "--width", "16", "--height", "16"])
        .args(["--iterations", "1", "--connect", &w.addr, "--token", secret])
        .arg(procs::cornell())
        .arg("--out")
        .arg(dir.join("b.exr"))
        .env_remove("SPPM_TOKEN")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", procs::stderr(&o));
}
