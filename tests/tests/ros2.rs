//! ROS 2 sees the stack over DDS: an independent DDS implementation (Eclipse Cyclone DDS's
//! Python package, with the standard ROS 2 definitions and the shipped `pushstack_msgs`) on
//! another host subscribes to the bridge during a run and its values are those of the plant's
//! trace; a stop from ROS 2 holds the robot and ends the task; a bridge killed mid-run costs
//! only the ROS 2 view.
//!
//! DDS discovers by multicast, so every DDS participant here runs in a network namespace this
//! test makes and removes, on a veth pair with addresses from 198.18.0.0/15:
//!
//! ```text
//!   lab (supervisor, bridge)  198.18.4.1 ──veth── 198.18.4.2  ros (Cyclone DDS subscriber)
//! ```

mod common;

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use common::netns::{in_host, ip, Hosts};
use common::{alone_on_the_machine, read_trace, scratch, signal, LiveRun};

/// The lab PC and the ROS 2 computer, joined on subnet `198.18.<subnet>.0/24`. Multicast
/// goes over the pair (the hosts have no other route).
fn build_hosts(tag: &str, subnet: u8) -> (Hosts, String, String) {
    let mut hosts = Hosts::new();
    let (lab, ros) = (
        hosts.add(&format!("{tag}lab")),
        hosts.add(&format!("{tag}ros")),
    );
    let pid = std::process::id() % 100_000;
    let (lab_dev, ros_dev) = (format!("{tag}l{pid}"), format!("{tag}r{pid}"));
    Hosts::link(
        &lab,
        &lab_dev,
        &format!("198.18.{subnet}.1/24"),
        &ros,
        &ros_dev,
        &format!("198.18.{subnet}.2/24"),
    );
    for (ns, dev) in [(&lab, &lab_dev), (&ros, &ros_dev)] {
        ip(&["-n", ns, "route", "add", "224.0.0.0/4", "dev", dev]);
    }
    (hosts, lab, ros)
}

/// A robot file that bridges to `domain` on the lab host's address only.
fn robot_file(dir: &Path, domain: u16, subnet: u8) -> PathBuf {
    let path = dir.join("robot.toml");
    std::fs::write(
        &path,
        format!(
            "[ros2]\ndomain_id = {domain}\ninterface = \"198.18.{subnet}.1\"\nrate_hz = 100.0\n"
        ),
    )
    .unwrap();
    path
}

/// The Cyclone DDS subscriber on the ROS 2 host, printing what it received as JSON.
fn start_subscriber(ros: &str, domain: u16, subnet: u8, extra: &[&str]) -> Child {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let script = root.join("python/ros2_subscriber.py");
    let msg_dir = root.join("../ros2/pushstack_msgs/msg");
    let config = format!(
        "<CycloneDDS><Domain Id=\"any\"><General><Interfaces>\
         <NetworkInterface address=\"198.18.{subnet}.2\"/>\
         </Interfaces></General></Domain></CycloneDDS>"
    );
    in_host(ros, &common::python::interpreter())
        .arg(script)
        .arg(format!("--domain={domain}"))
        .arg(format!("--msg-dir={}", msg_dir.display()))
        .args(["--timeout=300", "--silent-after=5"])
        .args(extra)
        .env("CYCLONEDDS_URI", config)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("start the Cyclone DDS subscriber")
}

/// What the subscriber received.
fn received(child: Child) -> serde_json::Value {
    let output = child.wait_with_output().expect("subscriber");
    assert!(
        output.status.success(),
        "the Cyclone DDS subscriber failed:\n{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap_or_else(|e| {
        panic!(
            "the subscriber printed no JSON ({e}):\n{}\n{}",
            String::from_utf8_lossy(&output.stdout),
            String::from_utf8_lossy(&output.stderr)
        )
    })
}

fn rows<'a>(value: &'a serde_json::Value, topic: &str) -> &'a Vec<serde_json::Value> {
    value[topic]
        .as_array()
        .unwrap_or_else(|| panic!("no {topic} in the output"))
}

fn f(row: &serde_json::Value, i: usize) -> f64 {
    row[i]
        .as_f64()
        .unwrap_or_else(|| panic!("column {i} of {row}"))
}

fn stamp_of(row: &serde_json::Value) -> (u64, u64) {
    (row[0].as_u64().unwrap(), row[1].as_u64().unwrap())
}

#[test]
fn cyclone_dds_on_another_host_decodes_the_bridge_s_topics_and_they_match_the_trace() {
    let (hosts, lab, ros) = build_hosts("d1", 4);
    let dir = scratch("ros2-values");
    let robot = robot_file(&dir, 41, 4);
    let trace = dir.join("trace.csv");
    let subscriber = start_subscriber(&ros, 41, 4, &[]);
    let run = in_host(&lab, &common::supervisor_exe())
        .arg("run")
        .arg("--ros2")
        .arg(format!("--robot={}", robot.display()))
        .arg(format!("--trace={}", trace.display()))
        .env("RUST_LOG", "warn")
        .output()
        .expect("run the supervisor");
    let stdout = String::from_utf8_lossy(&run.stdout);
    let context = format!("{stdout}\n{}", String::from_utf8_lossy(&run.stderr));
    assert_eq!(run.status.code(), Some(0), "{context}");
    assert!(
        stdout.contains("ROS 2: topics under /pushstack on DDS domain 41"),
        "{context}"
    );
    let got = received(subscriber);
    drop(hosts);

    let states = rows(&got, "robot_state");
    let wrenches = rows(&got, "wrench");
    let poses = rows(&got, "tcp_pose");
    eprintln!(
        "Cyclone DDS received: {} robot_state, {} wrench, {} tcp_pose, {} tf, {} twist_command, {} action_status",
        states.len(),
        wrenches.len(),
        poses.len(),
        rows(&got, "tf").len(),
        rows(&got, "twist_command").len(),
        rows(&got, "action_status").len()
    );
    assert!(states.len() > 100, "only {} states came", states.len());
    // Decimated to 100 Hz from the 1 kHz plant: ten cycles apart, in order, none twice.
    let seqs: Vec<u64> = states.iter().map(|r| r[2].as_u64().unwrap()).collect();
    let mut gaps: Vec<u64> = seqs.windows(2).map(|w| w[1] - w[0]).collect();
    assert!(gaps.iter().all(|&g| g > 0), "states out of order");
    gaps.sort_unstable();
    assert_eq!(gaps[gaps.len() / 2], 10, "median gap of {seqs:?}");

    // Every wrench and pose has the state of its stamp, and carries that state's values.
    let by_stamp: HashMap<(u64, u64), &serde_json::Value> =
        states.iter().map(|r| (stamp_of(r), r)).collect();
    let trace_rows = read_trace(&trace);
    let by_cycle: HashMap<u64, &common::TraceRow> =
        trace_rows.iter().map(|r| (r.cycle, r)).collect();
    let mut compared = 0;
    for w in wrenches {
        assert_eq!(w[2], "pushstack/tool", "the sensor's frame: {w}");
        let Some(state) = by_stamp.get(&stamp_of(w)) else {
            continue;
        };
        let seq = state[2].as_u64().unwrap();
        for axis in 0..6 {
            assert_eq!(f(w, 3 + axis), f(state, 4 + axis), "wrench vs state {seq}");
        }
        let row = by_cycle
            .get(&seq)
            .unwrap_or_else(|| panic!("no trace row for state {seq}"));
        for axis in 0..3 {
            let (dds, traced) = (f(w, 3 + axis), row.force[axis]);
            assert!(
                (dds - traced).abs() <= 1e-9 * traced.abs().max(1.0),
                "state {seq}: force {axis} {dds} over DDS, {traced} in the trace"
            );
        }
        compared += 1;
    }
    // Each topic's endpoints are discovered on their own, so the streams start at different
    // cycles; from the first state on, (nearly) every wrench has its state.
    let first_state = states.iter().map(stamp_of).min().unwrap();
    let joinable = wrenches
        .iter()
        .filter(|w| stamp_of(w) >= first_state)
        .count();
    assert!(
        compared * 10 >= joinable * 9 && compared > 100,
        "only {compared} of {joinable} wrenches matched a state"
    );
    let mut poses_compared = 0;
    for p in poses {
        assert_eq!(p[2], "world");
        let Some(state) = by_stamp.get(&stamp_of(p)) else {
            continue;
        };
        let row = by_cycle[&state[2].as_u64().unwrap()];
        for axis in 0..3 {
            assert!(
                (f(p, 3 + axis) - row.tcp[axis]).abs() <= 1e-9,
                "{p} vs {row:?}"
            );
        }
        poses_compared += 1;
    }
    assert!(poses_compared > 100, "{poses_compared} poses compared");

    // The tool and the block on /tf, under world; the action reports, reliable.
    let tf = rows(&got, "tf");
    let last = tf.last().expect("no tf").as_array().unwrap();
    let children: Vec<&str> = last.iter().map(|t| t[1].as_str().unwrap()).collect();
    assert_eq!(children[0], "pushstack/tool", "{children:?}");
    assert!(children.len() >= 2, "no object on tf: {children:?}");
    assert!(last.iter().all(|t| t[0] == "world"));
    let statuses = rows(&got, "action_status");
    let done = statuses.iter().filter(|s| s[2] == 1).count();
    assert!(done >= 3, "{done} actions done over DDS: {statuses:?}");
    assert!(!rows(&got, "twist_command").is_empty());
}

#[test]
fn a_stop_from_ros_2_holds_the_robot_within_a_few_cycles_and_ends_the_task() {
    // A wall-clock run: alone, so that another test's load cannot stretch its cycles.
    let _alone = alone_on_the_machine();
    let (hosts, lab, ros) = build_hosts("d2", 5);
    let dir = scratch("ros2-stop");
    let robot = robot_file(&dir, 42, 5);
    let trace = dir.join("trace.csv");
    // 1.5 s of wrenches at 100 Hz: the push is under way.
    let subscriber = start_subscriber(&ros, 42, 5, &["--stop-after=150"]);
    let run = in_host(&lab, &common::supervisor_exe())
        .arg("run")
        .args(["--ros2", "--clock", "realtime"])
        .arg(format!("--robot={}", robot.display()))
        .arg(format!("--trace={}", trace.display()))
        .env("RUST_LOG", "warn")
        .output()
        .expect("run the supervisor");
    let got = received(subscriber);
    drop(hosts);
    let stdout = String::from_utf8_lossy(&run.stdout);
    let context = format!("{stdout}\n{}", String::from_utf8_lossy(&run.stderr));
    assert!(!got["stop_sent"].is_null(), "no stop sent: {context}");
    assert_ne!(
        run.status.code(),
        Some(0),
        "the task did not end: {context}"
    );
    let line = stdout
        .lines()
        .find(|l| l.contains("stopped on an operator request (ros2 /pushstack/stop"))
        .unwrap_or_else(|| panic!("the stop is not reported as such:\n{context}"));
    let at: u64 = line
        .split("received at state ")
        .nth(1)
        .and_then(|rest| rest.split(':').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no state in `{line}`"));
    let rows = read_trace(&trace);
    let held_from = rows
        .iter()
        .filter(|r| r.cycle > at)
        .find(|r| r.command == [0.0; 6])
        .unwrap_or_else(|| panic!("never held after state {at}"))
        .cycle;
    eprintln!("stop seen by the bridge at state {at}; held from state {held_from}");
    assert!(
        held_from - at <= 200,
        "held {} cycles after the request",
        held_from - at
    );
    let held: Vec<_> = rows.iter().filter(|r| r.cycle >= held_from).collect();
    assert!(held.len() >= 10, "only {} held cycles traced", held.len());
    assert!(
        held.iter().all(|r| r.command == [0.0; 6]),
        "the robot moved again after the hold"
    );
}

#[test]
fn a_bridge_killed_mid_run_leaves_the_push_unharmed_and_is_reported_as_a_warning() {
    let _alone = alone_on_the_machine();
    let (hosts, lab, _ros) = build_hosts("d3", 6);
    let dir = scratch("ros2-kill");
    let robot = robot_file(&dir, 43, 6);
    let robot_arg = format!("--robot={}", robot.display());
    let mut run = LiveRun::start_in_host(
        &lab,
        "bridgekill",
        &["--ros2", "--clock", "realtime", &robot_arg],
        |c| {
            c.env("RUST_LOG", "warn");
        },
    );
    run.wait_for("translate", Duration::from_secs(60))
        .unwrap_or_else(|| panic!("the task did not get going:\n{}", run.transcript()));
    let bridge = run
        .service_pid("ros2-bridge")
        .unwrap_or_else(|| panic!("no bridge running:\n{}", run.transcript()));
    signal(bridge, libc::SIGKILL);
    run.wait_for(
        "WARNING: the ROS 2 bridge exited (signal: 9 (SIGKILL))",
        Duration::from_secs(10),
    )
    .unwrap_or_else(|| panic!("the bridge's death is not reported:\n{}", run.transcript()));
    let transcript = run.transcript();
    let (code, stdout) = run.finish();
    drop(hosts);
    assert_eq!(code, Some(0), "{stdout}\n{transcript}");
    assert!(stdout.contains("SUCCESS"), "{stdout}");
    assert!(!stdout.contains("FAULT"), "{stdout}");
}

#[test]
fn a_stack_told_to_wait_starts_on_a_start_from_ros_2_and_not_before() {
    let (hosts, lab, ros) = build_hosts("d4", 7);
    let dir = scratch("ros2-start");
    let robot = robot_file(&dir, 44, 7);
    let mut text = std::fs::read_to_string(&robot).unwrap();
    text.push_str("start_from_ros2 = true\n");
    std::fs::write(&robot, text).unwrap();
    // 2 s of states at 100 Hz, the robot waiting.
    let subscriber = start_subscriber(&ros, 44, 7, &["--start-after=200"]);
    let run = in_host(&lab, &common::supervisor_exe())
        .arg("run")
        .args(["--ros2", "--clock", "realtime"])
        .arg(format!("--robot={}", robot.display()))
        .env("RUST_LOG", "warn")
        .output()
        .expect("run the supervisor");
    let got = received(subscriber);
    drop(hosts);
    let stdout = String::from_utf8_lossy(&run.stdout);
    let context = format!("{stdout}\n{}", String::from_utf8_lossy(&run.stderr));
    assert_eq!(run.status.code(), Some(0), "{context}");
    let sent_at = got["start_sent"]
        .as_u64()
        .unwrap_or_else(|| panic!("no start sent: {context}"));
    let waiting = stdout
        .find("waiting for a start from ROS 2")
        .unwrap_or_else(|| panic!("{context}"));
    let started = stdout
        .find("started from ROS 2 (ros2 /pushstack/start")
        .unwrap_or_else(|| panic!("{context}"));
    let first_phase = stdout.find("phase 1/4: reach").unwrap();
    assert!(waiting < started && started < first_phase, "{context}");
    // The first action came only after the start was sent (at state `sent_at`).
    let line = stdout
        .lines()
        .find(|l| l.contains("phase 1/4: reach"))
        .unwrap();
    let reach_at = common::plant_time_of(line.trim());
    assert!(
        reach_at * 1000.0 >= sent_at as f64,
        "reach at {reach_at} s, the start sent at state {sent_at}: {context}"
    );
}

/// Bad `[ros2]` settings are refused before anything starts, naming the field.
#[test]
fn a_mistyped_ros2_section_is_refused_with_the_field_named() {
    let dir = scratch("ros2-bad");
    for (text, field) in [
        ("[ros2]\nnamespace = \"pushstack\"\n", "ros2.namespace"),
        ("[ros2]\nnamespace = \"/Push-Stack\"\n", "ros2.namespace"),
        ("[ros2]\ndomain_id = 300\n", "ros2.domain_id"),
        ("[ros2]\nrate_hz = -1.0\n", "ros2.rate_hz"),
        ("[ros2]\ninterface = \"127.0.0.1\"\n", "ros2.interface"),
        ("[ros2]\nrate = 10.0\n", "rate"),
        ("[ros2]\nstart_from_ros2 = true\n", "ros2.start_from_ros2"),
    ] {
        let robot = dir.join("robot.toml");
        std::fs::write(&robot, text).unwrap();
        // Refused when the file is read: no bridge, no DDS, no namespace needed.
        let output = Command::new(common::supervisor_exe())
            .arg("run")
            .arg(format!("--robot={}", robot.display()))
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{text}: {stderr}");
        assert!(stderr.contains(field), "{text}: {stderr}");
    }
}
