//! `supervisor krc-check` against the KRC emulator on loopback, as against a real controller:
//! a healthy link, a link with its drives off, one that loses most answers, one from the
//! wrong host, silence, and an address that does not parse. The emulator never enters command
//! mode: krc-check only monitors.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use common::{alone_on_the_machine, free_udp_port, scratch, signal, supervisor_exe};

/// An emulated KRC sending to `port` on loopback, with the given fault options; its log goes
/// to a file of the scratch directory.
struct Krc {
    child: Child,
    log: PathBuf,
}

impl Krc {
    fn start(dir: &Path, port: u16, faults: &[&str]) -> Krc {
        let log = dir.join(format!("krc-sim-{port}.log"));
        let child = Command::new(supervisor_exe())
            .arg("krc-sim")
            .args(["--port", &port.to_string(), "--lenient-quality"])
            .args(["--cycles", "60000", "--rt-priority", "90"])
            .args(faults)
            .env("RUST_LOG", "info")
            .stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).expect("log file"))
            .spawn()
            .expect("start the emulated KRC");
        let krc = Krc { child, log };
        // Sending once it says so.
        let deadline = Instant::now() + Duration::from_secs(20);
        while !krc.log().contains("emulated KRC") {
            assert!(Instant::now() < deadline, "the emulator never came up");
            std::thread::sleep(Duration::from_millis(10));
        }
        krc
    }

    fn log(&self) -> String {
        std::fs::read_to_string(&self.log).unwrap_or_default()
    }

    /// Stops the emulator; its whole log.
    fn stop(mut self) -> String {
        signal(self.child.id() as i32, libc::SIGTERM);
        let _ = self.child.wait();
        self.log()
    }
}

/// The emulator's log shows that it never entered command mode.
fn assert_never_commanded(log: &str) {
    assert!(log.contains("command_entries: 0"), "{log}");
    assert!(!log.contains("interface now Command"), "{log}");
}

fn krc_check(args: &[&str]) -> Output {
    Command::new(supervisor_exe())
        .arg("krc-check")
        .args(args)
        .env("RUST_LOG", "warn")
        .output()
        .expect("run krc-check")
}

fn text(output: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&output.stdout).into_owned(),
        String::from_utf8_lossy(&output.stderr).into_owned(),
    )
}

#[test]
fn a_healthy_link_is_reported_and_never_commanded() {
    let _alone = alone_on_the_machine();
    let dir = scratch("krc-check-healthy");
    let port = free_udp_port();
    let krc = Krc::start(&dir, port, &[]);
    let output = krc_check(&["--krc", &format!("127.0.0.1:{port}"), "--seconds", "2"]);
    let log = krc.stop();
    let (out, err) = text(&output);
    assert_eq!(output.status.code(), Some(0), "{out}\n{err}\n{log}");
    for needle in [
        "krc-check: the KRC at 127.0.0.1",
        "FRI interface: monitor mode, quality PERFECT",
        "cycle time:    1.000 ms",
        "arrivals p50",
        "answers (KRC): rate",
        "drives:        7 of 7 powered",
        "A1 ",
        "A7 ",
        "KRL handshake: $FRI_TO_BOOL[1] FALSE, $FRI_TO_INT[1] 0, $FRI_TO_INT[2] 0",
        "ready for a start request",
        "verdict: HEALTHY",
    ] {
        assert!(out.contains(needle), "no `{needle}` in:\n{out}");
    }
    assert_never_commanded(&log);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn drives_off_are_a_problem_with_its_fix_also_in_json() {
    let _alone = alone_on_the_machine();
    let dir = scratch("krc-check-drives-off");
    let port = free_udp_port();
    let off = ["--drives-off-at", "0", "--drives-off-for", "1000000"];
    let krc = Krc::start(&dir, port, &off);
    let krc_addr = format!("127.0.0.1:{port}");
    let output = krc_check(&["--krc", &krc_addr, "--seconds", "1", "--json"]);
    let log = krc.stop();
    let (out, err) = text(&output);
    assert_eq!(output.status.code(), Some(1), "{out}\n{err}");
    let report: serde_json::Value = serde_json::from_str(&out).expect("JSON report");
    assert_eq!(report["drives"]["powered"], 0, "{out}");
    let problems = report["problems"].as_array().expect("problems");
    assert!(
        problems.iter().any(|p| {
            p["what"].as_str().unwrap().contains("drives off")
                && p["fix"].as_str().unwrap().contains("switch the drives on")
        }),
        "{out}"
    );
    assert_never_commanded(&log);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_link_that_loses_its_answers_names_the_network_and_the_kernel() {
    let _alone = alone_on_the_machine();
    let dir = scratch("krc-check-drops");
    let port = free_udp_port();
    let krc = Krc::start(&dir, port, &["--drop-prob", "0.9"]);
    let output = krc_check(&["--krc", &format!("127.0.0.1:{port}"), "--seconds", "2"]);
    let log = krc.stop();
    let (out, err) = text(&output);
    assert_eq!(output.status.code(), Some(1), "{out}\n{err}");
    assert!(out.contains("quality UNACCEPTABLE"), "{out}");
    assert!(out.contains("verdict: 1 PROBLEM"), "{out}");
    assert!(
        out.contains("fix: give the robot a network interface of its own")
            && out.contains("real-time kernel"),
        "{out}"
    );
    assert_never_commanded(&log);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn measurements_from_another_host_are_refused_and_named() {
    let _alone = alone_on_the_machine();
    let dir = scratch("krc-check-foreign");
    let port = free_udp_port();
    let krc = Krc::start(&dir, port, &[]);
    // The emulator sends from 127.0.0.1; the KRC is said to be 127.0.0.2.
    let started = Instant::now();
    let output = krc_check(&["--krc", &format!("127.0.0.2:{port}"), "--bind", "127.0.0.1"]);
    // A steady stream of refused datagrams does not hold off the first-measurement timeout
    // (about a second; generously bounded).
    let listened = started.elapsed();
    let log = krc.stop();
    let (out, err) = text(&output);
    assert!(listened < Duration::from_secs(20), "listened {listened:?}");
    assert_eq!(output.status.code(), Some(3), "{out}\n{err}");
    assert!(out.contains("came from other hosts (127.0.0.1)"), "{out}");
    assert!(out.contains("is --krc the KRC's address?"), "{out}");
    assert_never_commanded(&log);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn silence_says_what_to_check() {
    let port = free_udp_port();
    let started = Instant::now();
    let output = krc_check(&["--krc", &format!("127.0.0.1:{port}")]);
    let (out, err) = text(&output);
    assert_eq!(output.status.code(), Some(3), "{out}\n{err}");
    assert!(out.contains("verdict: NOTHING HEARD"), "{out}");
    assert!(out.contains("no datagram arrived at all"), "{out}");
    for needle in [
        "FRI configuration",
        "friOpen",
        "network interface",
        "firewall",
    ] {
        assert!(out.contains(needle), "no `{needle}` in:\n{out}");
    }
    // About a second of listening, generously bounded.
    assert!(started.elapsed() < Duration::from_secs(20));
}

#[test]
fn an_address_that_does_not_parse_is_bad_input() {
    for (krc, why) in [
        ("127.0.0.1:99999", "`99999` is not a UDP port"),
        ("127.0.0.1:x", "`x` is not a UDP port"),
        ("robot", "ADDR or ADDR:PORT"),
    ] {
        let output = krc_check(&["--krc", krc]);
        let (out, err) = text(&output);
        assert_eq!(output.status.code(), Some(2), "{krc}: {out}\n{err}");
        assert!(err.contains(why), "{krc}: {err}");
    }
    let output = krc_check(&["--krc", "127.0.0.1", "--seconds", "0"]);
    assert_eq!(output.status.code(), Some(2));
}
