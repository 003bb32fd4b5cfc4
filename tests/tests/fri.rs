//! The FRI path end to end: supervisor, controller, FRI driver and the KRC emulator running the
//! simulated physics, talking UDP on loopback the way a KUKA controller does; and its faults.

mod common;

use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use common::{
    alone_on_the_machine, free_udp_port, no_services_left, run_cli, scratch, signal,
    supervisor_exe, wait_for_death, LiveRun,
};
use shared_types::status;

const STARTUP: Duration = Duration::from_secs(30);

/// FRI interface state of command mode, as the link diagnostics carry it.
const COMMAND_MODE: u32 = 2;

/// What a recording says about which plant ran.
fn assert_recorded_through_the_fri_link(mcap: &Path) {
    let recorded = recorder::read_run(mcap).unwrap_or_else(|e| panic!("{e:#}"));
    assert!(
        !recorded.link_diagnostics.is_empty(),
        "no link diagnostics: the FRI driver did not run"
    );
    assert!(
        recorded
            .link_diagnostics
            .iter()
            .any(|d| d.state == COMMAND_MODE),
        "the KRC never entered command mode"
    );
    assert!(
        recorded
            .states
            .iter()
            .all(|s| s.status & status::SIMULATED == 0),
        "a state came from the simulated plant"
    );
    assert_recorded_joints_are_the_arms(&recorded);
}

/// The recorded joints are the ones the KRC measured: one per cycle beside the link
/// diagnostics, finite, moving with the arm, and through the LWR 4+ kinematics and the
/// default mounting exactly at the TCP the state of the same cycle reports (the emulator
/// computes the measured flange from the very joints it reports).
fn assert_recorded_joints_are_the_arms(recorded: &recorder::Run) {
    let joints = &recorded.joint_states;
    assert!(!joints.is_empty(), "no joint states recorded");
    assert!(
        joints.len().abs_diff(recorded.link_diagnostics.len()) <= 1,
        "{} joint states, {} link diagnostics",
        joints.len(),
        recorded.link_diagnostics.len()
    );
    let mounting = fri_driver::mounting::Mounting::default();
    let mut compared = 0;
    let mut low = [f64::INFINITY; 7];
    let mut high = [f64::NEG_INFINITY; 7];
    let mut largest_external: f64 = 0.0;
    for j in joints {
        for array in [
            &j.position,
            &j.commanded_position,
            &j.torque,
            &j.external_torque,
        ] {
            assert!(array.iter().all(|v| v.is_finite()), "seq {}: {j:?}", j.seq);
        }
        for (axis, q) in j.position.iter().enumerate() {
            low[axis] = low[axis].min(*q);
            high[axis] = high[axis].max(*q);
        }
        largest_external = j
            .external_torque
            .iter()
            .fold(largest_external, |m, t| m.max(t.abs()));
        let Ok(index) = recorded.states.binary_search_by_key(&j.seq, |s| s.seq) else {
            continue;
        };
        let state = &recorded.states[index];
        assert_eq!(state.stamp_ns, j.stamp_ns, "seq {}", j.seq);
        let q = fri_driver::lwr::JointVector::from_column_slice(&j.position);
        let tcp = mounting.tcp_in_world(&fri_driver::lwr::forward_kinematics(&q));
        let p = tcp.translation.vector;
        let r = state.tcp_pose.position;
        let off = ((p.x - r[0]).powi(2) + (p.y - r[1]).powi(2) + (p.z - r[2]).powi(2)).sqrt();
        // The wire's f32: well under a micrometre of a TCP a metre out.
        assert!(
            off < 1e-5,
            "seq {}: joints put the TCP {off} m off: {p:?} for {r:?} (flange {:?})",
            j.seq,
            fri_driver::lwr::forward_kinematics(&q)
        );
        let o = state.tcp_pose.orientation;
        let c = tcp.rotation.coords;
        let dot = (c[0] * o[0] + c[1] * o[1] + c[2] * o[2] + c[3] * o[3]).abs();
        let angle = 2.0 * dot.min(1.0).acos();
        assert!(
            angle < 1e-4,
            "seq {}: joints turn the TCP by {angle} rad",
            j.seq
        );
        compared += 1;
    }
    assert!(
        compared * 10 >= joints.len() * 9,
        "{compared} of {} joint states had their robot state recorded",
        joints.len()
    );
    let travel = (0..7).map(|a| high[a] - low[a]).fold(0.0, f64::max);
    assert!(
        travel > 0.01,
        "the joints hardly moved: {low:?} .. {high:?}"
    );
    assert!(
        largest_external > 0.1,
        "no external joint torque during a push: {largest_external} N·m"
    );
}

#[test]
fn the_default_task_succeeds_through_the_fri_driver_and_the_krc_emulator() {
    let _alone = alone_on_the_machine();
    let dir = scratch("fri");
    let mcap = dir.join("fri.mcap");
    let run = run_cli(
        &dir,
        None,
        &["--plant", "fri", "--record", mcap.to_str().unwrap()],
    );
    assert_eq!(run.code(), Some(0), "{}\n{}", run.stdout(), run.stderr());
    assert!(run.number("position_error") < 0.02, "{}", run.stdout());
    assert!(run.number("yaw_change_deg").abs() < 5.0, "{}", run.stdout());
    assert_eq!(run.summary.as_ref().unwrap()["clock"], "realtime");
    // The robot states came from the FRI driver, over a link in command mode.
    assert_recorded_through_the_fri_link(&mcap);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn the_fri_plant_refuses_lockstep_and_traces() {
    let dir = scratch("fri-bad-args");
    let run = run_cli(&dir, None, &["--plant", "fri", "--clock", "lockstep"]);
    assert_eq!(run.code(), Some(2), "{}", run.stderr());
    assert!(run.stderr().contains("wall clock"), "{}", run.stderr());
    let trace = dir.join("fri-trace.csv");
    let run = run_cli(
        &dir,
        None,
        &["--plant", "fri", "--trace", trace.to_str().unwrap()],
    );
    assert_eq!(run.code(), Some(2), "{}", run.stderr());
    assert!(
        run.stderr()
            .contains("--trace records the simulated plant; use --record with --plant fri"),
        "{}",
        run.stderr()
    );
    assert!(!trace.exists(), "a trace was written");
}

#[test]
fn a_krc_address_needs_the_fri_plant() {
    let dir = scratch("krc-without-fri");
    let run = run_cli(&dir, None, &["--krc", "127.0.0.1:49938"]);
    assert_eq!(run.code(), Some(2));
    assert!(
        run.stderr().contains("--krc needs --plant fri"),
        "{}",
        run.stderr()
    );
}

#[test]
fn killing_the_fri_driver_mid_push_is_named_and_leaves_nothing_running() {
    let _alone = alone_on_the_machine();
    let dir = scratch("fri-kill-driver");
    let mcap = dir.join("killed.mcap");
    let mut run = LiveRun::start(
        "fri-kill",
        &["--plant", "fri", "--record", mcap.to_str().unwrap()],
    );
    if run.wait_for_line("phase 3/4: push", STARTUP).is_none() {
        let (_, out) = run.finish();
        panic!("the push never started:\n{out}");
    }
    std::thread::sleep(Duration::from_millis(300));
    for service in ["krc-sim", "recorder", "controller"] {
        assert!(run.service_pid(service).is_some(), "no {service} running");
    }
    let driver = run.service_pid("fri-driver").expect("driver running");
    signal(driver, libc::SIGKILL);
    let killed_at = Instant::now();
    let named_at = wait_for_death("fri-driver", &mut run, "fri");
    let instance = run.instance.clone();
    let (code, out) = run.finish();
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("summary: FAILED"), "{out}");
    let report = named_at.saturating_duration_since(killed_at);
    assert!(report < Duration::from_secs(1), "named after {report:?}");
    // The emulated KRC, the controller and the recorder are all gone, and the recorder
    // finished its file.
    assert!(no_services_left(&instance), "services left running");
    assert_recorded_through_the_fri_link(&mcap);
    std::fs::remove_dir_all(&dir).ok();
}

/// Every state the KRC measured after missing an answer (its missed-answer counter in the
/// link diagnostics of the same cycle rose) is flagged `answer_missed`, and no other is; the
/// burst made some.
fn assert_missed_answers_flagged(mcap: &Path) {
    let recorded = recorder::read_run(mcap).unwrap_or_else(|e| panic!("{e:#}"));
    let misses: std::collections::HashMap<u64, u64> = recorded
        .link_diagnostics
        .iter()
        .map(|d| (d.seq, d.misses))
        .collect();
    let mut flagged = 0;
    for state in &recorded.states {
        let (Some(now), Some(before)) = (
            misses.get(&state.seq),
            state.seq.checked_sub(1).and_then(|seq| misses.get(&seq)),
        ) else {
            continue;
        };
        let missed = state.status & status::ANSWER_MISSED != 0;
        assert_eq!(
            missed,
            now > before,
            "state {}: misses {before} -> {now}",
            state.seq
        );
        flagged += usize::from(missed);
    }
    assert!(flagged >= 40, "{flagged} states flagged answer_missed");
}

/// Whether some socket on this machine is bound to UDP `port`.
fn udp_port_bound(port: u16) -> bool {
    let wanted = format!(":{port:04X}");
    ["/proc/net/udp", "/proc/net/udp6"].iter().any(|table| {
        std::fs::read_to_string(table).is_ok_and(|text| {
            text.lines().skip(1).any(|line| {
                line.split_whitespace()
                    .nth(1)
                    .is_some_and(|local| local.ends_with(&wanted))
            })
        })
    })
}

/// An emulated KRC of the test's own, standing in for a real one at `--krc`: it runs the
/// default task's physics and loses `count` answers in a row from cycle `start`.
fn krc_with_a_drop_burst(dir: &Path, instance: &str, port: u16, start: u64, count: u64) -> Child {
    let task = dir.join("task.toml");
    std::fs::write(&task, shared_types::schema::DEFAULT_TASK_TOML).expect("task file");
    Command::new(supervisor_exe())
        .arg("krc-sim")
        .args(["--task", task.to_str().unwrap(), "--instance", instance])
        .args(["--port", &port.to_string(), "--lenient-quality"])
        .args(["--drop-start", &start.to_string()])
        .args(["--drop-count", &count.to_string()])
        .args(["--cycles", "120000"])
        // As the stack's own emulator runs: above the driver it tests.
        .args(["--rt-priority", "90"])
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the emulated KRC")
}

#[test]
fn a_drop_burst_on_the_fri_link_is_named_and_leaves_nothing_running() {
    let _alone = alone_on_the_machine();
    let dir = scratch("fri-drop-burst");
    let port = free_udp_port();
    let krc = format!("127.0.0.1:{port}");
    let mcap = dir.join("burst.mcap");
    let mut run = LiveRun::start(
        "fri-burst",
        &[
            "--plant",
            "fri",
            "--krc",
            &krc,
            "--record",
            mcap.to_str().unwrap(),
        ],
    );
    // The driver binds its port first, as with a real KRC that sends to it.
    let deadline = Instant::now() + STARTUP;
    while !udp_port_bound(port) {
        assert!(Instant::now() < deadline, "the driver never bound {krc}");
        std::thread::sleep(Duration::from_millis(10));
    }
    // 60 answers lost from the emulator's fifth second: more than the 40 its thresholds
    // allow, early in the push (it starts at about 3.5 s and lasts some 15 s).
    let emulator = krc_with_a_drop_burst(&dir, &run.instance, port, 5000, 60);
    let fault = run.wait_for("FAULT:", Duration::from_secs(60));
    let instance = run.instance.clone();
    let (code, out) = run.finish();
    // The emulator is this test's own child, not the stack's: stopped here.
    signal(emulator.id() as i32, libc::SIGTERM);
    let emulated = emulator.wait_with_output().expect("emulator output");
    let emulator_log = String::from_utf8_lossy(&emulated.stderr);
    let (_, fault) = fault.unwrap_or_else(|| panic!("no fault named:\n{out}"));
    assert!(
        fault.contains(
            "FAULT: the fri-driver exited unexpectedly (exit status: 1; the KRC left command \
             mode: communication quality fell below BAD)"
        ),
        "{fault}\n{out}"
    );
    let pushing = out.find("phase 3/4: push");
    assert!(
        pushing.is_some() && pushing < out.find("FAULT:"),
        "the burst did not land in the push:\n{out}"
    );
    assert_eq!(code, Some(1), "{out}");
    assert!(out.contains("summary: FAILED"), "{out}");
    assert!(no_services_left(&instance), "services left running");
    // It was the burst that made the KRC fall back, and nothing else.
    assert!(
        emulator_log.contains("fallback at") && emulator_log.matches("fallback at").count() == 1,
        "{emulator_log}"
    );
    assert_missed_answers_flagged(&mcap);
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_dry_run_holds_still_in_command_mode_and_runs_no_action() {
    let _alone = alone_on_the_machine();
    let dir = scratch("fri-dry-run");
    let run = run_cli(
        &dir,
        None,
        &["--plant", "fri", "--dry-run", "--dry-run-seconds", "2"],
    );
    let (out, err) = (run.stdout(), run.stderr());
    assert_eq!(run.code(), Some(0), "{out}\n{err}");
    let report = run.summary.as_ref().expect("the dry run's report");
    for drift in ["commanded_drift", "measured_drift"] {
        let mm = report[drift]["max_translation_mm"].as_f64().unwrap();
        let deg = report[drift]["max_rotation_deg"].as_f64().unwrap();
        assert!(mm < 0.5 && deg < 0.5, "{drift}: {mm} mm, {deg}°\n{out}");
    }
    assert!(run.number("commanded_s") >= 2.0, "{out}");
    assert_eq!(report["actions_run"], 0, "{out}");
    assert_eq!(report["left_command_mode_cleanly"], true, "{out}");
    assert!(
        out.contains("KRC in command mode: holding a zero twist"),
        "{out}"
    );
    assert!(
        out.contains("the driver left command mode and exited"),
        "{out}"
    );
    assert!(out.contains("dry run: SUCCESS"), "{out}");
    assert!(out.contains("actions:         none run"), "{out}");
    // No phase of the task started: no push ran.
    assert!(!out.contains("phase "), "{out}");
    assert!(
        out.contains("left command mode: cleanly, at the stop request"),
        "{out}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_dry_run_needs_the_fri_plant() {
    let dir = scratch("dry-run-sim");
    let run = run_cli(&dir, None, &["--dry-run"]);
    assert_eq!(run.code(), Some(2), "{}", run.stderr());
    assert!(
        run.stderr().contains("--dry-run checks the FRI link"),
        "{}",
        run.stderr()
    );
}

#[test]
fn a_dry_run_against_a_krc_at_an_address_enters_and_leaves_command_mode_once() {
    let _alone = alone_on_the_machine();
    let port = free_udp_port();
    let krc = format!("127.0.0.1:{port}");
    let args = [
        "--plant",
        "fri",
        "--krc",
        &krc,
        "--dry-run",
        "--dry-run-seconds",
        "1",
    ];
    let run = LiveRun::start("fri-dry-krc", &args);
    let deadline = Instant::now() + STARTUP;
    while !udp_port_bound(port) {
        assert!(Instant::now() < deadline, "the driver never bound {krc}");
        std::thread::sleep(Duration::from_millis(10));
    }
    let emulator = Command::new(supervisor_exe())
        .arg("krc-sim")
        .args(["--port", &port.to_string(), "--lenient-quality"])
        .args(["--cycles", "60000", "--rt-priority", "90"])
        .env("RUST_LOG", "info")
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the emulated KRC");
    let (code, out) = run.finish();
    signal(emulator.id() as i32, libc::SIGTERM);
    let emulated = emulator.wait_with_output().expect("emulator output");
    let emulator_log = String::from_utf8_lossy(&emulated.stderr);
    assert_eq!(code, Some(0), "{out}\n{emulator_log}");
    assert!(out.contains("dry run: SUCCESS"), "{out}");
    assert!(out.contains(&format!("krc:             {krc}")), "{out}");
    assert!(
        emulator_log.contains("command_entries: 1"),
        "{emulator_log}"
    );
    assert!(!emulator_log.contains("fallback at"), "{emulator_log}");
}
