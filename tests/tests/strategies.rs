//! Control strategies of the method through the real processes: online calibration of a
//! biased, drifting, noisy sensor.

mod common;

use common::{default_task_with, read_trace, run_cli, scratch};

const ERRORS: &str =
    "height_above_tcp = 0.05\nerrors = { bias = [0.3, -0.4, 1.5, 0.02, -0.03, 0.1], \
                      drift = [0.0, 0.0, 0.01, 0.0, 0.0, 0.001], \
                      noise = [0.2, 0.2, 0.2, 0.005, 0.005, 0.005], seed = 11 }";

/// The reach phase of a run: how it ended, and the TCP's height then (from the trace), m.
fn reach_end(run: &common::CliRun, trace: &std::path::Path) -> (String, f64) {
    let reach = &run.summary.as_ref().expect("summary")["phases"][0];
    assert_eq!(reach["action"], "reach", "{}", run.stdout());
    let dt = shared_types::schema::default_task().scene().physics.dt;
    let cycle = (reach["end_s"].as_f64().unwrap() / dt).round() as u64;
    let row = read_trace(trace)
        .into_iter()
        .find(|r| r.cycle == cycle)
        .unwrap_or_else(|| panic!("no trace row for cycle {cycle}"));
    (reach["reason"].as_str().unwrap().to_string(), row.tcp[2])
}

#[test]
fn online_calibration_makes_a_biased_noisy_sensor_usable() {
    let dir = scratch("calibration");
    let calibrated = dir.join("calibrated.toml");
    std::fs::write(
        &calibrated,
        default_task_with(&[("height_above_tcp = 0.05", ERRORS)]),
    )
    .unwrap();
    let calibrated_trace = dir.join("calibrated.csv");
    let run = run_cli(
        &dir,
        Some(&calibrated),
        &["--trace", calibrated_trace.to_str().unwrap()],
    );
    assert_eq!(run.code(), Some(0), "{}\n{}", run.stdout(), run.stderr());
    assert!(run.number("position_error") < 0.02, "{}", run.stdout());
    // Calibrated, the reach ends on the table (its surface is at z = 0).
    let (reason, table) = reach_end(&run, &calibrated_trace);
    assert_eq!(reason, "support contact");
    assert!(table.abs() < 0.005, "the reach ended at z = {table}");

    // The same sensor without calibration: the offset alone reads as support contact in the
    // air, and the task fails.
    let uncalibrated = dir.join("uncalibrated.toml");
    std::fs::write(
        &uncalibrated,
        default_task_with(&[
            ("height_above_tcp = 0.05", ERRORS),
            ("kind = \"reach\"", "kind = \"reach\"\ncalibrate = 0.0"),
            (
                "kind = \"translate\"",
                "kind = \"translate\"\ncalibrate = 0.0",
            ),
        ]),
    )
    .unwrap();
    let uncalibrated_trace = dir.join("uncalibrated.csv");
    let run = run_cli(
        &dir,
        Some(&uncalibrated),
        &["--trace", uncalibrated_trace.to_str().unwrap()],
    );
    assert_eq!(run.code(), Some(1), "{}", run.stdout());
    let (reason, height) = reach_end(&run, &uncalibrated_trace);
    assert_eq!(reason, "support contact", "{}", run.stdout());
    assert!(
        height > table + 0.02,
        "the uncalibrated reach ended at z = {height}, the table is at {table}:\n{}",
        run.stdout()
    );
    // Believing itself on the support, the tool never came down to the table.
    let lowest = read_trace(&uncalibrated_trace)
        .iter()
        .map(|r| r.tcp[2])
        .fold(f64::INFINITY, f64::min);
    assert!(lowest > table + 0.01, "the tool came down to z = {lowest}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn raise_and_reorient_run_as_data_in_the_action_sequence() {
    let dir = scratch("raise-reorient");
    let task = dir.join("task.toml");
    std::fs::write(
        &task,
        default_task_with(&[(
            "kind = \"disconnect\"\nspeed = 0.02\nheight = 0.05\n",
            "kind = \"disconnect\"\nspeed = 0.02\nheight = 0.05\n\n\
             [[actions]]\nkind = \"raise\"\nspeed = 0.02\nheight = 0.03\n\n\
             [[actions]]\nkind = \"reorient\"\nangular_speed = 0.2\nangle_deg = 30.0\n",
        )]),
    )
    .unwrap();
    let trace = dir.join("trace.csv");
    let run = run_cli(&dir, Some(&task), &["--trace", trace.to_str().unwrap()]);
    assert_eq!(run.code(), Some(0), "{}\n{}", run.stdout(), run.stderr());
    let phases = run.summary.as_ref().unwrap()["phases"]
        .as_array()
        .unwrap()
        .clone();
    let reasons: Vec<(&str, &str)> = phases
        .iter()
        .map(|p| (p["action"].as_str().unwrap(), p["reason"].as_str().unwrap()))
        .collect();
    assert_eq!(
        reasons[4..],
        [("raise", "height reached"), ("reorient", "angle reached")],
        "{reasons:?}"
    );
    // The tool ends 30° turned about the vertical, and higher than it disconnected.
    let text = std::fs::read_to_string(&trace).unwrap();
    let header: Vec<&str> = text.lines().next().unwrap().split(',').collect();
    let last: Vec<f64> = text
        .lines()
        .rfind(|l| !l.starts_with('#'))
        .unwrap()
        .split(',')
        .map(|v| v.parse().unwrap_or(f64::NAN))
        .collect();
    let col = |name: &str| last[header.iter().position(|h| *h == name).unwrap()];
    assert!(
        (col("tcp_pose.yaw").to_degrees() - 30.0).abs() < 1.0,
        "{}",
        col("tcp_pose.yaw")
    );
    assert!(
        col("tcp_pose.position.z") > 0.075,
        "{}",
        col("tcp_pose.position.z")
    );
    std::fs::remove_dir_all(&dir).ok();
}
