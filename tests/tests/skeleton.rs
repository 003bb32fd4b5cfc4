//! The walking skeleton end to end: the supervisor launches the real plant and controller
//! processes, which talk over iceoryx2, and the block ends where the task says.

use std::time::{Duration, Instant};

use supervisor::run::{run, RunOptions};
mod common;

use common::{default_task_with, processes_with, run_cli, scratch, supervisor_exe, LiveRun};

#[test]
fn the_default_task_pushes_the_block_to_the_goal() {
    let dir = scratch("default");
    let run = run_cli(&dir, None, &[]);
    assert_eq!(run.code(), Some(0), "{}\n{}", run.stdout(), run.stderr());
    assert!(run.number("position_error") < 0.02, "{}", run.stdout());
    assert!(run.number("yaw_change_deg").abs() < 5.0, "{}", run.stdout());
    // One line per phase as it happens, then the summary.
    let out = run.stdout();
    for phase in ["reach", "translate", "push", "disconnect"] {
        assert!(
            out.contains(&format!(": {phase}")),
            "no line for {phase}:\n{out}"
        );
    }
    assert!(out.contains("summary: SUCCESS"), "{out}");
    assert_eq!(
        run.number("missed_commands"),
        0.0,
        "lockstep never misses: {out}"
    );
}

/// The default task started 9 cm off the block's centre, with or without the alignment law:
/// the two runs differ in nothing else.
fn far_off_centre(align: bool, dir: &std::path::Path) -> common::CliRun {
    let task = dir.join(format!("far-off-centre-align-{align}.toml"));
    let text = default_task_with(&[
        ("align = true", &format!("align = {align}")),
        ("start_position = [0.04,", "start_position = [0.09,"),
    ]);
    std::fs::write(&task, text).unwrap();
    run_cli(dir, Some(&task), &[])
}

#[test]
fn without_alignment_a_far_off_centre_push_turns_or_loses_the_block() {
    let dir = scratch("open-loop");
    let run = far_off_centre(false, &dir);
    assert_eq!(
        run.code(),
        Some(1),
        "the task must fail:\n{}\n{}",
        run.stdout(),
        run.stderr()
    );
    let summary = run.summary.as_ref().unwrap();
    let turned = run.number("yaw_change_deg").abs() > 20.0;
    let lost = summary["phases"]
        .as_array()
        .unwrap()
        .iter()
        .any(|p| p["reason"] == "object contact lost");
    assert!(turned || lost, "{}", run.stdout());
}

#[test]
fn with_alignment_the_same_far_off_centre_start_succeeds() {
    let dir = scratch("closed-loop-far");
    let run = far_off_centre(true, &dir);
    assert_eq!(run.code(), Some(0), "{}\n{}", run.stdout(), run.stderr());
    assert!(run.number("position_error") < 0.02, "{}", run.stdout());
    assert!(run.number("yaw_change_deg").abs() < 5.0, "{}", run.stdout());
}

#[test]
fn two_lockstep_runs_give_bit_identical_traces() {
    let dir = scratch("determinism");
    let a = dir.join("a.csv");
    let b = dir.join("b.csv");
    let first = run_cli(&dir, None, &["--trace", a.to_str().unwrap()]);
    let second = run_cli(&dir, None, &["--trace", b.to_str().unwrap()]);
    assert_eq!(first.code(), Some(0), "{}", first.stderr());
    assert_eq!(second.code(), Some(0), "{}", second.stderr());
    let a = std::fs::read(&a).unwrap();
    let b = std::fs::read(&b).unwrap();
    assert!(a.len() > 100_000, "trace too short: {} bytes", a.len());
    assert!(a == b, "traces differ");
}

#[test]
fn two_stacks_run_at_the_same_time_without_interfering() {
    let dir = scratch("two-stacks");
    let exe = supervisor_exe();
    let task = shared_types::schema::default_task();
    let stacks: Vec<_> = ["left", "right"]
        .into_iter()
        .map(|name| {
            let options = RunOptions {
                clock: runtime::ClockMode::Lockstep,
                instance: None,
                trace: Some(dir.join(format!("{name}.csv"))),
                verbosity: supervisor::terminal::Verbosity::Silent,
                service_exe: Some(exe.clone()),
                cpu: None,
                record: None,
                foxglove: None,
                plant: supervisor::run::PlantChoice::Sim,
                start_step: supervisor::health::DEFAULT_START_STEP,
                robot: Default::default(),
            };
            let task = task.clone();
            std::thread::spawn(move || run(&task, &options).expect("stack runs"))
        })
        .collect();
    let summaries: Vec<_> = stacks.into_iter().map(|s| s.join().unwrap()).collect();
    for s in &summaries {
        assert!(s.success, "{s}");
    }
    assert_ne!(summaries[0].instance, summaries[1].instance);
    // Each stack saw only its own plant: both traces are the undisturbed one.
    let left = std::fs::read(dir.join("left.csv")).unwrap();
    let right = std::fs::read(dir.join("right.csv")).unwrap();
    assert!(left == right, "concurrent stacks produced different traces");
}

#[test]
fn an_invalid_task_file_is_refused_with_file_line_and_field() {
    let dir = scratch("bad-task");
    let task = dir.join("bad.toml");
    std::fs::write(&task, default_task_with(&[("mass = 2.0", "mass = -2.0")])).unwrap();
    let run = run_cli(&dir, Some(&task), &[]);
    assert_eq!(run.code(), Some(2));
    let err = run.stderr();
    assert!(err.contains("bad.toml:"), "{err}");
    assert!(err.contains("scene.objects[0].mass"), "{err}");
    assert!(err.contains("out of range"), "{err}");
    let missing = run_cli(&dir, Some(&dir.join("missing.toml")), &[]);
    assert_eq!(missing.code(), Some(2));
    assert!(
        missing.stderr().contains("cannot read"),
        "{}",
        missing.stderr()
    );
}

#[test]
fn ctrl_c_stops_the_run_and_reaps_every_service() {
    let mut run = LiveRun::start("ctrl-c", &["--clock", "realtime"]);
    // Up means the plant's and the controller's own processes run and the first action began.
    run.wait_for_line("phase 1/4", Duration::from_secs(30))
        .expect("the first action never started");
    let deadline = Instant::now() + Duration::from_secs(5);
    while run.service_pid("plant").is_none() || run.service_pid("controller").is_none() {
        assert!(Instant::now() < deadline, "services never started");
        std::thread::sleep(Duration::from_millis(20));
    }
    common::signal(run.child.id() as i32, libc::SIGINT);
    let instance = run.instance.clone();
    let (code, stdout) = run.finish();
    assert_eq!(code, Some(1), "{stdout}");
    assert!(
        stdout.contains("FAULT: interrupted by signal 2"),
        "{stdout}"
    );
    assert!(
        processes_with(&format!("--instance={instance} ")).is_empty(),
        "services outlived the supervisor"
    );
}

#[test]
fn scripts_get_the_summary_alone_as_json_or_quietly() {
    let dir = scratch("json");
    let json = run_cli(&dir, None, &["--json"]);
    assert_eq!(json.code(), Some(0), "{}", json.stderr());
    let out = json.stdout();
    assert_eq!(out.lines().count(), 1, "{out}");
    let parsed: serde_json::Value = serde_json::from_str(&out).expect("stdout is JSON");
    assert_eq!(parsed["success"], true);
    let quiet = run_cli(&dir, None, &["--quiet"]);
    let out = quiet.stdout();
    assert!(out.starts_with("summary: SUCCESS"), "{out}");
    assert!(!out.contains("phase"), "{out}");
    // JSON is quiet already: asking for both is no conflict.
    let both = run_cli(&dir, None, &["--quiet", "--json"]);
    assert_eq!(both.code(), Some(0), "{}", both.stderr());
    let out = both.stdout();
    assert_eq!(out.lines().count(), 1, "{out}");
    assert!(
        serde_json::from_str::<serde_json::Value>(&out).is_ok(),
        "{out}"
    );
    // A log written to a file (not a terminal) carries no colour codes.
    assert!(!both.stderr().contains('\u{1b}'), "{}", both.stderr());
}

#[test]
fn the_version_is_printed() {
    let out = std::process::Command::new(supervisor_exe())
        .arg("--version")
        .output()
        .unwrap();
    assert!(out.status.success());
    assert_eq!(
        String::from_utf8_lossy(&out.stdout).trim(),
        format!("supervisor {}", env!("CARGO_PKG_VERSION"))
    );
}

#[test]
fn the_default_task_also_succeeds_on_the_wall_clock() {
    let dir = scratch("realtime");
    let run = run_cli(&dir, None, &["--clock", "realtime"]);
    assert_eq!(run.code(), Some(0), "{}\n{}", run.stdout(), run.stderr());
    assert!(run.number("position_error") < 0.02, "{}", run.stdout());
    // Roughly as long on the wall as simulated (generous: this is a shared machine).
    let ratio = run.number("speed_ratio");
    assert!(ratio > 0.5 && ratio < 1.5, "realtime ran at {ratio}x");
}
