//! Control strategies of the method through the real processes: online calibration of a
//! biased, drifting, noisy sensor.

mod common;

use common::{default_task_with, run_cli, scratch};

const ERRORS: &str =
    "height_above_tcp = 0.05\nerrors = { bias = [0.3, -0.4, 1.5, 0.02, -0.03, 0.1], \
                      drift = [0.0, 0.0, 0.01, 0.0, 0.0, 0.001], \
                      noise = [0.2, 0.2, 0.2, 0.005, 0.005, 0.005], seed = 11 }";

#[test]
fn online_calibration_makes_a_biased_noisy_sensor_usable() {
    let dir = scratch("calibration");
    let calibrated = dir.join("calibrated.toml");
    std::fs::write(
        &calibrated,
        default_task_with(&[("height_above_tcp = 0.05", ERRORS)]),
    )
    .unwrap();
    let run = run_cli(&dir, Some(&calibrated), &[]);
    assert_eq!(run.code(), Some(0), "{}\n{}", run.stdout(), run.stderr());
    assert!(run.number("position_error") < 0.02, "{}", run.stdout());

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
    let run = run_cli(&dir, Some(&uncalibrated), &[]);
    assert_eq!(run.code(), Some(1), "{}", run.stdout());
}
