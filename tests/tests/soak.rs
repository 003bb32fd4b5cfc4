//! The one-minute soak of the normal suite: pushes back to back on both clocks with random
//! faults, every trial checked by `supervisor soak` itself (the fault named, the robot
//! stopped, no orphan, no growth in shared memory or the run root, the next run succeeds).
//! Its own test binary, so that no other test's stacks share the machine's shared memory
//! while it counts the files there.

mod common;

use std::process::Command;

use common::{scratch, supervisor_exe};

#[test]
fn a_minute_of_faults_leaves_every_trial_checked_and_nothing_behind() {
    let dir = scratch("soak");
    let json = dir.join("soak.json");
    let output = Command::new(supervisor_exe())
        .args(["soak", "--minutes", "1", "--seed", "7", "--json"])
        .arg(&json)
        .arg("--scratch")
        .arg(dir.join("trials"))
        .output()
        .expect("run the soak");
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(0), "{stdout}\n{stderr}");
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&json).unwrap()).unwrap();
    let trials = report["trials"].as_array().unwrap();
    assert!(trials.len() >= 4, "only {} trials:\n{stdout}", trials.len());
    let faults: std::collections::BTreeSet<&str> = trials
        .iter()
        .filter(|t| t["injected"] == true && t["fault"] != "none")
        .map(|t| t["fault"].as_str().unwrap())
        .collect();
    assert!(faults.len() >= 2, "faults injected: {faults:?}\n{stdout}");
    for t in trials {
        assert_eq!(t["problems"], serde_json::json!([]), "{t}");
        assert_eq!(t["orphans"], 0, "{t}");
        if t["injected"] == true && t["fault"] != "none" && t["fault"] != "slow-recorder" {
            assert_eq!(t["next_run_ok"], true, "{t}");
        }
    }
    assert!(
        stdout.contains("| fault | trials | injected | passed |"),
        "{stdout}"
    );
}
