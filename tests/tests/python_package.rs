//! The Python package (`python/pushstack`) against the real stack: its live subscriber reads
//! robot states through iceoryx2's Python package while a run goes on, and they must be the
//! plant's own (its trace); its loader reads the recording of that run into pandas, and it
//! must hold what the Rust reader finds.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use common::{python, read_trace, LiveRun};
use serde_json::Value;

fn package_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../python")
}

/// A Python command with the package on its path, as `pip install ./python` would put it.
fn python_with_package(script: &str) -> Command {
    let mut command = Command::new(python::interpreter());
    command
        .arg(
            Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("python")
                .join(script),
        )
        .env("PYTHONPATH", package_dir());
    command
}

#[test]
fn python_reads_live_states_and_loads_the_recording_as_the_stack_wrote_them() {
    let _alone = common::alone_on_the_machine();
    // The virtual environment first: made on a fresh machine, it takes longer than the run.
    python::interpreter();
    let dir = common::scratch("python-package");
    let trace = dir.join("trace.csv");
    let recording = dir.join("run.mcap");
    let run = LiveRun::start(
        "python",
        &[
            "--clock",
            "realtime",
            "--trace",
            trace.to_str().unwrap(),
            "--record",
            recording.to_str().unwrap(),
            // The Python interpreter starts beside the stack: on a loaded machine the stack's
            // start-up steps may take longer than their default bound.
            "--start-timeout",
            "30",
        ],
    );
    let instance = run.instance.clone();
    const WANTED: usize = 300;
    let live = python_with_package("live_states.py")
        .args([&instance, &WANTED.to_string(), "20"])
        .stderr(Stdio::piped())
        .output()
        .expect("run python");
    // Enough seen: Ctrl-C ends the run (and the plant writes its trace, the recorder its
    // file) without waiting for the task's end.
    common::signal(run.child.id() as i32, libc::SIGINT);
    let (code, stdout) = run.finish();
    assert!(code.is_some(), "{stdout}");
    assert!(!stdout.contains("incomplete"), "{stdout}");
    assert!(
        live.status.success(),
        "{}",
        String::from_utf8_lossy(&live.stderr)
    );
    let states: Vec<Value> = String::from_utf8_lossy(&live.stdout)
        .lines()
        .map(|line| serde_json::from_str(line).unwrap())
        .collect();
    assert_eq!(states.len(), WANTED);

    // Every state Python read is the plant's own: the very numbers of its trace.
    let rows = read_trace(&trace);
    for state in &states {
        let seq = state["seq"].as_u64().unwrap();
        let row = rows
            .iter()
            .find(|r| r.cycle == seq)
            .unwrap_or_else(|| panic!("no trace row for cycle {seq}"));
        let position = [
            state["tcp_pose.position.x"].as_f64().unwrap(),
            state["tcp_pose.position.y"].as_f64().unwrap(),
            state["tcp_pose.position.z"].as_f64().unwrap(),
        ];
        assert_eq!(position, row.tcp[..3], "cycle {seq}");
        // A state carries the decision of the cycle before it (the trace row records the
        // decision of its own cycle); before the first cycle the plant holds.
        let held_before = match seq {
            0 => shared_types::status::HOLDING,
            _ => {
                rows.iter()
                    .find(|r| r.cycle == seq - 1)
                    .unwrap_or_else(|| panic!("no trace row for cycle {}", seq - 1))
                    .status
            }
        };
        assert_eq!(
            state["status"].as_u64().unwrap() as u32 & shared_types::status::HOLDING,
            held_before & shared_types::status::HOLDING,
            "the hold bit of state {seq}"
        );
        assert!(!state.as_object().unwrap().contains_key("sent_ns"));
    }
    let seqs: Vec<u64> = states.iter().map(|s| s["seq"].as_u64().unwrap()).collect();
    assert!(seqs.windows(2).all(|w| w[0] < w[1]), "states in order");

    // The recording, through the package and pandas, against the Rust reader.
    let loaded = python_with_package("load_recording.py")
        .arg(&recording)
        .output()
        .expect("run python");
    assert!(
        loaded.status.success(),
        "{}",
        String::from_utf8_lossy(&loaded.stderr)
    );
    let found: Value = serde_json::from_slice(&loaded.stdout).unwrap();
    let rust = recorder::read_run(&recording).unwrap();
    assert_eq!(found["instance"], instance.as_str());
    assert_eq!(found["task"].as_str(), rust.task.as_deref());
    assert_eq!(found["rows"]["robot_state"], rust.states.len());
    assert_eq!(found["rows"]["twist_command"], rust.commands.len());
    assert_eq!(found["rows"]["action_status"], rust.statuses.len());
    let column = |name: &str| -> Vec<f64> {
        found["states"][name]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let of = |f: fn(&shared_types::RobotState) -> f64| -> Vec<f64> {
        rust.states.iter().map(f).collect()
    };
    assert_eq!(column("seq"), of(|s| s.seq as f64));
    assert_eq!(
        column("tcp_pose.position.x"),
        of(|s| s.tcp_pose.position[0])
    );
    assert_eq!(column("wrench.force.y"), of(|s| s.wrench.force[1]));
    assert_eq!(column("time_s"), of(|s| s.stamp_ns as f64 * 1e-9));
    // The columns are those of `supervisor csv`.
    let csv_dir = common::scratch("python-package-csv");
    let files = recorder::export_csv(&rust, &csv_dir, "run").unwrap();
    let header = std::fs::read_to_string(&files[0]).unwrap();
    let csv_columns: Vec<&str> = header.lines().next().unwrap().split(',').collect();
    let frame_columns: Vec<&str> = found["columns"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c.as_str().unwrap())
        .collect();
    for column in csv_columns {
        assert!(frame_columns.contains(&column), "no column {column}");
    }
}
