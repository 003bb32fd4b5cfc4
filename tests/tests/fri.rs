//! The FRI path end to end: supervisor, controller, FRI driver and the KRC emulator running the
//! simulated physics, talking UDP on loopback the way a KUKA controller does.

mod common;

use common::{run_cli, scratch};

#[test]
fn the_default_task_succeeds_through_the_fri_driver_and_the_krc_emulator() {
    let dir = scratch("fri");
    let run = run_cli(&dir, None, &["--plant", "fri"]);
    assert_eq!(run.code(), Some(0), "{}\n{}", run.stdout(), run.stderr());
    assert!(run.number("position_error") < 0.02, "{}", run.stdout());
    assert!(run.number("yaw_change_deg").abs() < 5.0, "{}", run.stdout());
    assert_eq!(run.summary.as_ref().unwrap()["clock"], "realtime");
}

#[test]
fn the_fri_plant_refuses_lockstep_and_traces() {
    let dir = scratch("fri-bad-args");
    let run = run_cli(&dir, None, &["--plant", "fri", "--clock", "lockstep"]);
    assert_eq!(run.code(), Some(2));
    assert!(run.stderr().contains("wall clock"), "{}", run.stderr());
    let run = run_cli(&dir, None, &["--krc", "127.0.0.1:49938"]);
    assert_eq!(run.code(), Some(2));
    assert!(
        run.stderr().contains("--krc needs --plant fri"),
        "{}",
        run.stderr()
    );
}
