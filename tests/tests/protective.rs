//! The robot file's protective limits, through the real processes, on the simulated plant and
//! through the FRI driver and the emulated KRC: a contact force over its limit is a protective
//! stop (the plant holds still, the supervisor names the limit and ends the task), and the
//! workspace box bounds where the TCP may go. And robot files a user got wrong.

mod common;

use std::path::{Path, PathBuf};

use common::{alone_on_the_machine, default_task_with, run_cli, scratch, CliRun};
use shared_types::{status, RobotState};

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).expect("write a file");
    path
}

/// `supervisor run [task] --plant PLANT --robot ROBOT --record MCAP`.
fn run_recorded(dir: &Path, task: Option<&Path>, plant: &str, robot: &Path, mcap: &Path) -> CliRun {
    let (robot, mcap) = (robot.to_str().unwrap(), mcap.to_str().unwrap());
    run_cli(
        dir,
        task,
        &["--plant", plant, "--robot", robot, "--record", mcap],
    )
}

fn states_of(mcap: &Path) -> Vec<RobotState> {
    recorder::read_run(mcap)
        .unwrap_or_else(|e| panic!("{e:#}"))
        .states
}

/// The force limit along the push (tool y) that the default push exceeds and the moves before
/// it do not: the block's friction alone is 2 kg · 9.81 m/s² · 0.4 = 7.8 N and the push
/// regulates toward 15 N, while touching the block takes under 7 N.
const PUSH_FORCE_LIMIT: &str = "[protective]\nmax_force = [80.0, 8.0, 80.0]\n";

fn pressing_too_hard(plant: &str) {
    let dir = scratch(&format!("protective-force-{plant}"));
    let robot = write(&dir, "lab.toml", PUSH_FORCE_LIMIT);
    let mcap = dir.join("run.mcap");
    let run = run_recorded(&dir, None, plant, &robot, &mcap);
    let out = run.stdout();
    assert_eq!(run.code(), Some(1), "{out}\n{}", run.stderr());
    // "FAULT: protective stop: |F_y| 8.4 N > 8 N", in the push.
    let fault = out
        .lines()
        .find(|l| l.contains("FAULT: protective stop: |F_y| "))
        .unwrap_or_else(|| panic!("no protective stop named:\n{out}"));
    assert!(fault.ends_with(" N > 8 N"), "{fault}");
    let value: f64 = fault
        .split("|F_y| ")
        .nth(1)
        .and_then(|rest| rest.split(' ').next())
        .and_then(|v| v.parse().ok())
        .unwrap_or_else(|| panic!("no value in {fault}"));
    assert!(value > 8.0, "{fault}");
    // In contact with the block: the push, or (through the emulated KRC, whose estimated
    // wrench rings at the impact) the touch that ends the translation.
    let touching = out
        .find("phase 2/4: translate")
        .unwrap_or_else(|| panic!("the tool never moved toward the block:\n{out}"));
    assert!(touching < out.find("FAULT:").unwrap(), "{out}");
    if plant == "sim" {
        assert!(
            out.find("phase 3/4: push") < out.find("FAULT:"),
            "not in the push:\n{out}"
        );
    }

    // The state that carries the stop carries the wrench over the limit, and from there on the
    // plant holds: every later state holds and the tool comes to rest at once (the FRI driver
    // ramps its commanded motion down at its acceleration limit, a millimetre or so).
    let states = states_of(&mcap);
    let first = states
        .iter()
        .position(|s| s.status & status::PROTECTIVE_STOP != 0)
        .expect("a state with the protective stop");
    let stopped = &states[first];
    assert!(stopped.wrench.force[1].abs() > 8.0, "{stopped:?}");
    assert_eq!(stopped.protective_stop.limit, 8.0);
    // A state reports the decision that moved the robot into it: the hold shows from the
    // next one on. The supervisor ends the task as soon as it sees the stop, so a few follow.
    let after = &states[first..];
    assert!(after.len() >= 2, "no state after the stop");
    assert!(after[1..].iter().all(|s| s.status & status::HOLDING != 0));
    assert!(after
        .iter()
        .all(|s| s.status & status::PROTECTIVE_STOP != 0));
    let drift = after
        .iter()
        .map(|s| distance(s.tcp_pose.position, stopped.tcp_pose.position))
        .fold(0.0, f64::max);
    let allowed = if plant == "sim" { 1e-4 } else { 5e-3 };
    assert!(drift < allowed, "the tool moved {drift} m after the stop");
    std::fs::remove_dir_all(&dir).ok();
}

fn distance(a: [f64; 3], b: [f64; 3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn a_push_that_presses_too_hard_is_a_protective_stop_on_the_simulated_plant() {
    let _alone = alone_on_the_machine();
    pressing_too_hard("sim");
}

#[test]
fn a_push_that_presses_too_hard_is_a_protective_stop_through_the_fri_driver() {
    let _alone = alone_on_the_machine();
    pressing_too_hard("fri");
}

/// The box's far face in y, short of where the push would carry the tool (about 0.21 m).
const WORKSPACE_FACE_Y: f64 = 0.05;

fn leaving_the_workspace(plant: &str) -> CliRun {
    let dir = scratch(&format!("protective-box-{plant}"));
    let robot = write(
        &dir,
        "lab.toml",
        &format!(
            "[protective]\nworkspace_min = [-0.5, -0.5, -0.05]\n\
             workspace_max = [0.5, {WORKSPACE_FACE_Y}, 0.5]\n"
        ),
    );
    let task = write(
        &dir,
        "task.toml",
        &default_task_with(&[("timeout = 60.0", "timeout = 15.0")]),
    );
    let mcap = dir.join("run.mcap");
    let run = run_recorded(&dir, Some(&task), plant, &robot, &mcap);
    let out = run.stdout();
    // The push cannot reach its goal past the face: the task fails, and says how often the
    // plant held the tool at the boundary.
    assert_eq!(run.code(), Some(1), "{out}\n{}", run.stderr());
    assert!(run.number("workspace_clamped") > 0.0, "{out}");
    assert!(out.contains("held at the workspace boundary"), "{out}");
    let states = states_of(&mcap);
    assert!(
        states
            .iter()
            .any(|s| s.status & status::WORKSPACE_CLAMPED != 0),
        "no state says it was clamped"
    );
    // Measured: in Cartesian impedance the arm lags its commanded frame against the block,
    // it does not lead it; a millimetre allows for the integration of the last step.
    let farthest = states
        .iter()
        .map(|s| s.tcp_pose.position[1])
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(
        farthest <= WORKSPACE_FACE_Y + 1e-3,
        "the TCP reached y = {farthest} m, beyond the face at {WORKSPACE_FACE_Y} m"
    );
    assert!(
        farthest > WORKSPACE_FACE_Y - 0.02,
        "the TCP stopped at y = {farthest} m, well before the face"
    );
    std::fs::remove_dir_all(&dir).ok();
    run
}

#[test]
fn the_tool_stays_inside_the_workspace_box_on_the_simulated_plant() {
    let _alone = alone_on_the_machine();
    leaving_the_workspace("sim");
}

#[test]
fn the_tool_stays_inside_the_workspace_box_through_the_fri_driver() {
    let _alone = alone_on_the_machine();
    leaving_the_workspace("fri");
}

/// A robot file the user got wrong: refused before anything starts, with the file, the line
/// and the field.
fn refused(text: &str, expected: &[&str]) {
    let dir = scratch("protective-bad-robot");
    let robot = write(&dir, "lab.toml", text);
    let run = run_cli(&dir, None, &["--robot", robot.to_str().unwrap()]);
    assert_eq!(run.code(), Some(2), "{}\n{}", run.stdout(), run.stderr());
    let err = run.stderr();
    for part in expected {
        assert!(err.contains(part), "`{part}` not in:\n{err}");
    }
    assert!(run.summary.is_none(), "a run started");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_mistyped_field_in_the_robot_file_is_refused_with_its_line() {
    refused(
        "[protective]\nmax_forse = [40.0, 40.0, 60.0]\n",
        &["lab.toml:2:", "max_forse"],
    );
}

#[test]
fn a_krc_address_that_does_not_parse_is_refused_with_its_line() {
    refused(
        "[krc]\naddress = \"192.168.0.300\"\nport = 49938\n",
        &["lab.toml:2:", "address"],
    );
}

#[test]
fn a_protective_limit_out_of_range_is_refused_with_its_field() {
    refused(
        "[protective]\nmax_force = [40.0, 40.0, 600.0]\n",
        &["lab.toml:2:", "field `protective.max_force`", "600"],
    );
    refused(
        "[protective]\nworkspace_min = [0.0, 0.0, 0.0]\nworkspace_max = [1.0, -1.0, 1.0]\n",
        &["lab.toml:3:", "field `protective.workspace_max`", "empty"],
    );
}

#[test]
fn a_task_names_its_robot_file_and_a_missing_one_is_refused() {
    let _alone = alone_on_the_machine();
    let dir = scratch("protective-task-robot");
    let task = write(
        &dir,
        "task.toml",
        &format!(
            "robot_file = \"lab.toml\"\n{}",
            shared_types::schema::DEFAULT_TASK_TOML
        ),
    );
    let run = run_cli(&dir, Some(&task), &[]);
    assert_eq!(run.code(), Some(2), "{}", run.stderr());
    assert!(
        run.stderr()
            .contains(&format!("{}", dir.join("lab.toml").display())),
        "{}",
        run.stderr()
    );
    // Beside the task, it is read: its limit stops the push.
    write(&dir, "lab.toml", PUSH_FORCE_LIMIT);
    let run = run_cli(&dir, Some(&task), &[]);
    assert_eq!(run.code(), Some(1), "{}", run.stdout());
    assert!(
        run.stdout().contains("FAULT: protective stop: |F_y|"),
        "{}",
        run.stdout()
    );
    std::fs::remove_dir_all(&dir).ok();
}
