//! `supervisor bench` end to end: a short run of the real stack and of every baseline must
//! give a complete, sane report. Timing itself is never judged here (a loaded test machine
//! may be slow); the bounds are only those no working loop can break.

use std::process::Command;

mod common;

use common::{alone_on_the_machine, scratch, supervisor_exe};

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

/// Run `supervisor bench ARGS --out <scratch>/bench.json`, which must succeed: its standard
/// output and its JSON report.
fn run_bench(scratch_name: &str, args: &[&str]) -> (String, serde_json::Value) {
    let json_path = scratch(scratch_name).join("bench.json");
    let output = Command::new(supervisor_exe())
        .arg("bench")
        .args(args)
        .arg("--out")
        .arg(&json_path)
        .output()
        .expect("run the bench");
    let stdout = String::from_utf8_lossy(&output.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(0), "{stdout}\n{stderr}");
    let report = serde_json::from_str(&std::fs::read_to_string(&json_path).unwrap()).unwrap();
    (stdout, report)
}

#[test]
fn a_short_bench_reports_every_distribution_and_target() {
    let _alone = alone_on_the_machine();
    let (stdout, report) = run_bench("bench", &["--cycles", "400", "--runs", "1"]);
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
        "spread over 1 runs",
        "targets:",
        "real-time measures in force:",
    ] {
        assert!(stdout.contains(needle), "no `{needle}` in:\n{stdout}");
    }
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
fn a_bench_with_the_live_view_sets_it_beside_the_stack_alone() {
    let _alone = alone_on_the_machine();
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .expect("a free port")
        .port();
    let foxglove = format!("--foxglove=127.0.0.1:{port}");
    let (stdout, report) = run_bench(
        "bench-beside",
        &["--cycles", "800", "--runs", "2", "--no-lockstep", &foxglove],
    );
    assert!(
        stdout.contains("beside the loop: the Foxglove live view"),
        "{stdout}"
    );
    assert_eq!(
        stdout.matches("served live to Foxglove").count(),
        1,
        "one note, however many runs: {stdout}"
    );
    let beside = &report["beside"];
    for side in ["alone_p50_per_run_us", "with_p50_per_run_us"] {
        let runs = beside[side].as_array().unwrap();
        assert_eq!(runs.len(), 2, "{side}: {beside}");
        assert!(runs.iter().all(|p| p.as_f64().unwrap() > 0.0), "{beside}");
    }
    for side in ["alone", "with"] {
        histogram_is_sane(&report, &format!("beside.{side}.round_trip"), 200);
    }
    // Two runs of each show a noise, so the verdict is given (whichever it is: timing is not
    // judged here).
    assert!(beside["within_noise"].is_boolean(), "{beside}");
    let targets = report["targets"].as_array().unwrap();
    let last = targets.last().unwrap();
    assert_eq!(last["limit"], "within noise", "{last}");
    assert_eq!(last["met"], beside["within_noise"], "{last}");
}

#[test]
fn a_short_fri_bench_reports_every_hop_the_baselines_and_the_link_quality() {
    let _alone = alone_on_the_machine();
    let (stdout, report) = run_bench(
        "bench-fri",
        &["--plant", "fri", "--cycles", "500", "--runs", "1"],
    );
    for needle in [
        "stack: KRC round trip",
        "stack: driver → controller hop",
        "stack: controller compute",
        "bare FRI remote: KRC round trip",
        "iceoryx2 ping-pong: round trip",
        "KRC, stack:",
        "KRC, bare remote:",
        "late commands:",
        "spread over 1 runs",
        "targets:",
    ] {
        assert!(stdout.contains(needle), "no `{needle}` in:\n{stdout}");
    }
    assert_eq!(report["config"]["cycles"], 500);
    assert_eq!(report["config"]["runs"], 1);
    assert!(report["config"]["command"]
        .as_str()
        .unwrap()
        .starts_with("supervisor bench --plant fri --cycles 500 --runs 1"));

    // Both loops ran their KRC cycles (less a warm-up and the last, unjudged, of the run),
    // and most were answered in time. (One run keeps the test short on a loaded machine,
    // where every process start takes seconds; the pooling of runs is tested in the bench
    // crate.)
    for l in ["stack", "bare"] {
        let cycles = report[l]["cycles"].as_u64().unwrap();
        assert!((250..500).contains(&cycles), "{l}: {cycles} cycles");
        for h in ["round_trip", "to_remote", "remote_answer"] {
            histogram_is_sane(&report, &format!("{l}.{h}"), cycles / 2);
        }
        assert!(report[l]["missed"].as_u64().unwrap() <= cycles / 2, "{l}");
        let quality = &report[l]["quality"];
        let counted: u64 = ["perfect", "ok", "bad", "unacceptable"]
            .iter()
            .map(|q| quality[q].as_u64().unwrap())
            .sum();
        assert!(counted > 0 && counted <= cycles, "{l}: {quality}");
        assert!(report[l]["fallbacks"].is_u64(), "{l}");
    }
    // Only the stack has a controller, and it was in command mode.
    let stack = &report["stack"];
    let cycles = stack["cycles"].as_u64().unwrap();
    for h in ["publish", "to_controller", "compute", "sense_to_command"] {
        histogram_is_sane(&report, &format!("stack.{h}"), cycles / 2);
    }
    assert!(stack["commanding"].as_u64().unwrap() > 0, "{stack}");
    assert!(
        stack["late_commands"].as_u64().unwrap() <= stack["commanded_states"].as_u64().unwrap()
    );
    assert!(report["bare"]["compute"]["count"] == 0);
    assert!(report["bare"]["commanding"] == 0);
    assert!(report["driver_held"].is_u64(), "{}", report["driver_held"]);
    histogram_is_sane(&report, "ipc.round_trip", 250);

    let spread = report["spread"].as_array().unwrap();
    assert_eq!(spread.len(), 7);
    for s in spread {
        assert_eq!(s["per_run"].as_array().unwrap().len(), 1, "{s}");
        assert!(
            s["min"].as_f64().unwrap() <= s["max"].as_f64().unwrap(),
            "{s}"
        );
    }
    let targets = report["targets"].as_array().unwrap();
    assert_eq!(targets.len(), 4);
    for t in targets {
        assert!(t["met"].is_boolean(), "every target measured: {t}");
    }
    let rt = report["rt"].as_array().unwrap();
    assert_eq!(rt.len(), 6, "{rt:?}");
}

#[test]
fn a_bad_fri_core_map_or_run_count_is_refused_before_anything_starts() {
    for (args, needle) in [
        (
            &["--plant", "fri", "--cores", "plant=0,controller=1"][..],
            "unknown role",
        ),
        (
            &["--plant", "fri", "--cores", "driver=4096"][..],
            "CPU 4096",
        ),
        (&["--runs", "0"][..], "--runs"),
        (&["--plant", "fri", "--load", "1"][..], "--load"),
        (&["--cycles", "2", "--runs", "3"][..], "--runs"),
    ] {
        let output = Command::new(supervisor_exe())
            .arg("bench")
            .args(args)
            .output()
            .expect("run the bench");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert!(stderr.contains(needle), "{args:?}: {stderr}");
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
