//! `supervisor bench` end to end: a short run of the real stack and of every baseline must
//! give a complete, sane report. Timing itself is never judged here (a loaded test machine
//! may be slow); the bounds are only those no working loop can break.

use std::process::Command;

mod common;

use common::{scratch, supervisor_exe};

fn histogram_is_sane(report: &serde_json::Value, path: &str, min_count: u64) {
    let mut h = report;
    for key in path.split('.') {
        h = &h[key];
    }
    let count = h["count"]
        .as_u64()
        .unwrap_or_else(|| panic!("{path}: no count"));
    assert!(
        count >= min_count,
        "{path}: {count} samples, expected >= {min_count}"
    );
    let p = |k: &str| h[k].as_f64().unwrap_or_else(|| panic!("{path}: no {k}"));
    let (p50, p90, p99, p999, max) = (
        p("p50_us"),
        p("p90_us"),
        p("p99_us"),
        p("p999_us"),
        p("max_us"),
    );
    assert!(p50 >= 0.0, "{path}: p50 {p50}");
    assert!(
        p50 <= p90 && p90 <= p99 && p99 <= p999 && p999 <= max,
        "{path}: {h}"
    );
    // A second per message would be a broken loop, not a slow machine.
    assert!(p50 < 1_000_000.0, "{path}: p50 {p50} µs");
    let over: Vec<u64> = h["over_us"]
        .as_array()
        .unwrap_or_else(|| panic!("{path}: no over_us"))
        .iter()
        .map(|v| v.as_u64().unwrap())
        .collect();
    assert_eq!(over.len(), 4, "{path}");
    assert!(over.windows(2).all(|w| w[0] >= w[1]), "{path}: {over:?}");
    assert!(over[0] <= count, "{path}");
}

#[test]
fn a_short_bench_reports_every_distribution_and_target() {
    let dir = scratch("bench");
    let json_path = dir.join("bench.json");
    let output = Command::new(supervisor_exe())
        .args(["bench", "--cycles", "400", "--out"])
        .arg(&json_path)
        .output()
        .expect("run the bench");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(0), "{stdout}\n{stderr}");
    for needle in [
        "stack: plant → controller hop",
        "stack: controller compute",
        "stack: controller → plant hop",
        "stack: sense → command",
        "stack: plant loop wake-up lateness",
        "(a) bare timer loop",
        "(b) iceoryx2 ping-pong",
        "(c) stack loop over UDP",
        "deadline misses",
        "ratios stack/baseline",
        "targets:",
        "real-time measures in force:",
    ] {
        assert!(stdout.contains(needle), "no `{needle}` in:\n{stdout}");
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
    assert_eq!(report["config"]["cycles"], 400);
    assert!(report["config"]["command"]
        .as_str()
        .unwrap()
        .starts_with("supervisor bench --cycles 400"));

    // The stack ran its cycles, most of them answered (a warm-up is left out).
    let stack = &report["stack"];
    let cycles = stack["cycles"].as_u64().unwrap();
    assert!((200..=400).contains(&cycles), "stack cycles {cycles}");
    for h in [
        "lateness",
        "to_receiver",
        "compute",
        "to_sender",
        "round_trip",
    ] {
        histogram_is_sane(&report, &format!("stack.{h}"), cycles / 2);
    }
    assert!(stack["deadline_misses"].as_u64().unwrap() <= cycles);
    // Hops add up: a round trip is never shorter than its parts' medians suggest by much,
    // and compute is part of it.
    let rt = stack["round_trip"]["p50_us"].as_f64().unwrap();
    let compute = stack["compute"]["p50_us"].as_f64().unwrap();
    assert!(rt >= compute, "round trip {rt} < compute {compute}");

    histogram_is_sane(&report, "timer.lateness", 400);
    for baseline in ["ipc", "udp"] {
        let cycles = report[baseline]["cycles"].as_u64().unwrap();
        assert!(cycles >= 400, "{baseline}: {cycles} cycles");
        for h in ["lateness", "to_receiver", "to_sender", "round_trip"] {
            histogram_is_sane(&report, &format!("{baseline}.{h}"), cycles / 2);
        }
    }

    let lockstep = &report["lockstep"];
    assert_eq!(lockstep["success"], true, "{lockstep}");
    assert!(lockstep["speed_ratio"].as_f64().unwrap() > 0.0);

    let targets = report["targets"].as_array().unwrap();
    assert_eq!(targets.len(), 6);
    for t in targets {
        assert!(t["met"].is_boolean(), "every target measured: {t}");
    }
    let rt = report["rt"].as_array().unwrap();
    assert_eq!(rt.len(), 7, "{rt:?}");
    for p in rt {
        let measures = p["measures"].as_str().unwrap();
        assert!(measures.contains("mlockall"), "{p}");
        assert!(measures.contains("SCHED_FIFO"), "{p}");
    }
}

#[test]
fn a_bad_core_map_is_refused_before_anything_starts() {
    let output = Command::new(supervisor_exe())
        .args(["bench", "--cycles", "10", "--cores", "plant=4096"])
        .output()
        .expect("run the bench");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("CPU 4096"), "{stderr}");
}
