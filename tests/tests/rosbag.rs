//! `supervisor export --ros2`: a recorded run as a rosbag2 bag, read back with independent
//! readers (the `rosbags` and `mcap` Python packages, `tests/python/check_rosbag.py`) and
//! held against the recording.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use common::{python, run_cli, scratch, supervisor_exe};
use serde_json::Value;

fn export(args: &[&Path]) -> Output {
    Command::new(supervisor_exe())
        .arg("export")
        .args(args)
        .output()
        .expect("run supervisor export")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn check_rosbag(bag: &Path, recording: &Path) -> Value {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let script = root.join("python/check_rosbag.py");
    let output = Command::new(python::interpreter())
        .arg(&script)
        .arg(bag)
        .arg(recording)
        .arg(root.join("../ros2/pushstack_msgs/msg"))
        .output()
        .expect("run python");
    assert!(
        output.status.success(),
        "{} failed:\n{}",
        script.display(),
        text(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap_or_else(|e| {
        panic!(
            "{} printed no JSON ({e}):\n{}",
            script.display(),
            text(&output.stdout)
        )
    })
}

#[test]
fn a_recorded_run_exports_as_a_bag_that_rosbags_decodes_message_by_message() {
    let dir = scratch("rosbag");
    let recording = dir.join("run.mcap");
    let run = run_cli(&dir, None, &["--record", recording.to_str().unwrap()]);
    assert_eq!(run.code(), Some(0), "{}\n{}", run.stdout(), run.stderr());
    let recorded = recorder::read_run(&recording).unwrap();

    let bag = dir.join("run_bag");
    let out = export(&[Path::new("--ros2"), &recording, &bag]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(
        text(&out.stdout),
        format!(
            "{}\n{}\n",
            bag.join("metadata.yaml").display(),
            bag.join("run_bag_0.mcap").display()
        )
    );

    let found = check_rosbag(&bag, &recording);
    println!("{found:#}");

    // Every topic with every message, none decimated: as many as the recording holds.
    let states = recorded.states.len() as u64;
    let commands = recorded.commands.len() as u64;
    let expected = [
        ("/pushstack/wrench", states),
        ("/pushstack/tcp_pose", states),
        ("/tf", states),
        ("/pushstack/robot_state", states),
        ("/pushstack/twist_command", commands),
        ("/pushstack/twist_command/full", commands),
        ("/pushstack/action_command", recorded.actions.len() as u64),
        ("/pushstack/action_status", recorded.statuses.len() as u64),
    ];
    assert!(states > 1000 && commands > 1000, "{states} {commands}");
    let topics = found["topics"].as_object().unwrap();
    assert_eq!(
        topics.keys().collect::<std::collections::BTreeSet<_>>(),
        expected
            .iter()
            .map(|(name, _)| name.to_string())
            .collect::<std::collections::BTreeSet<_>>()
            .iter()
            .collect()
    );
    for (name, count) in expected {
        let topic = &topics[name];
        assert_eq!(topic["decoded"], count, "{name} decoded");
        assert_eq!(topic["metadata_count"], count, "{name} in metadata.yaml");
        assert_eq!(topic["format"], "cdr", "{name}");
        assert_eq!(topic["schema_matches_typestore"], true, "{name}");
    }
    assert_eq!(
        topics["/pushstack/robot_state"]["type"],
        "pushstack_msgs/msg/RobotState"
    );
    assert_eq!(topics["/tf"]["type"], "tf2_msgs/msg/TFMessage");
    let qos = |name: &str| topics[name]["qos"][0].clone();
    assert_eq!(qos("/pushstack/wrench")["durability"], "volatile");
    assert_eq!(qos("/pushstack/wrench")["depth"], 10);
    assert_eq!(
        qos("/pushstack/action_status")["durability"],
        "transient_local"
    );
    assert_eq!(qos("/tf")["depth"], 100);

    let total: u64 = topics
        .values()
        .map(|t| t["decoded"].as_u64().unwrap())
        .sum();
    let metadata = &found["metadata"];
    assert_eq!(metadata["message_count"], total);
    assert_eq!(metadata["file_message_counts"][0], total);
    assert_eq!(metadata["storage"], "mcap");
    assert_eq!(metadata["version"], 9);
    assert_eq!(found["mcap"]["message_count"], total);

    // On the recording's wall clock: the first state at its log time, plant time after.
    let first_log = recorded
        .log
        .iter()
        .find(|(channel, _)| *channel == recorder::Channel::RobotState)
        .unwrap()
        .1;
    assert_eq!(metadata["start_time"], first_log);
    let span = recorded.states.last().unwrap().stamp_ns - recorded.states[0].stamp_ns;
    // rosbags counts the last nanosecond in.
    assert_eq!(metadata["duration"], span + 1);

    // Every recorded state once, in order (the checker holds them pair by pair): 0..N-1 with
    // no gap; only the plant's last state repeats its cycle. Should the recorder itself have
    // lost states (it never holds the loop back), the bag has the recording's gap, no other.
    let seqs = &found["robot_state_seqs"];
    assert_eq!(seqs["first"], 0);
    let mut steps: Vec<u64> = recorded
        .states
        .windows(2)
        .map(|w| w[1].seq - w[0].seq)
        .collect();
    steps.sort();
    steps.dedup();
    assert_eq!(seqs["steps"], serde_json::json!(steps), "{seqs}");
    let gapless = steps.iter().all(|step| *step <= 1);
    if !gapless {
        eprintln!("note: the recording lacks states (steps {steps:?}); the bag has the same gap");
    }
    assert_eq!(seqs["distinct_are_0_to_last"], gapless, "{seqs}");
    for repeat in seqs["repeats"].as_array().unwrap() {
        assert_eq!(repeat["last"], true, "{seqs}");
        let status = repeat["status"].as_u64().unwrap() as u32;
        assert_ne!(status & shared_types::status::SHUTTING_DOWN, 0, "{seqs}");
    }

    // Each state, wrench and pose equal the recorded state's, on one stamp per cycle.
    for (what, wrong) in found["wrong"].as_object().unwrap() {
        assert_eq!(wrong, 0, "{what} differs from the recording");
    }
    let sample = &found["sample"];
    let seq = sample["seq"].as_u64().unwrap();
    let state = recorded.states.iter().find(|s| s.seq == seq).unwrap();
    for (axis, value) in state.wrench.force.iter().enumerate() {
        assert_eq!(sample["force"][axis].as_f64().unwrap(), *value, "{sample}");
    }
    for (axis, value) in state.wrench.torque.iter().enumerate() {
        assert_eq!(sample["torque"][axis].as_f64().unwrap(), *value, "{sample}");
    }
    assert_eq!(sample["wrench_frame_id"], "pushstack/tool");

    // The tool and the task's objects on /tf.
    let task = shared_types::schema::parse_task(
        recorded.task.as_deref().unwrap(),
        Path::new("attached task"),
        None,
    )
    .unwrap();
    let mut children: Vec<String> = task
        .scene()
        .objects
        .iter()
        .map(|o| format!("pushstack/{}", o.name))
        .collect();
    children.push("pushstack/tool".into());
    children.sort();
    assert_eq!(found["tf_children"], serde_json::json!(children));

    // The storage file as rosbag2's MCAP storage writes it.
    let mcap = &found["mcap"];
    assert_eq!(mcap["profile"], "ros2");
    assert_eq!(mcap["schema_encodings"], serde_json::json!(["ros2msg"]));
    assert_eq!(mcap["message_encodings"], serde_json::json!(["cdr"]));
    assert_eq!(
        mcap["channel_metadata_keys"],
        serde_json::json!(["offered_qos_profiles"])
    );
    assert_eq!(mcap["metadata_records"], serde_json::json!(["rosbag2"]));
    assert_eq!(mcap["schema_names"].as_array().unwrap().len(), 8);

    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn export_refuses_a_missing_or_damaged_recording_and_an_existing_bag() {
    let dir = scratch("rosbag-refusals");
    let ros2 = Path::new("--ros2");

    let missing = dir.join("missing.mcap");
    let out = export(&[ros2, &missing, &dir.join("a")]);
    assert!(!out.status.success());
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("cannot read") && stderr.contains("missing.mcap"),
        "{stderr}"
    );
    assert!(!dir.join("a").exists());

    let garbage = dir.join("garbage.mcap");
    std::fs::write(&garbage, b"this is not an mcap file").unwrap();
    let out = export(&[ros2, &garbage, &dir.join("b")]);
    assert!(!out.status.success());
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("garbage.mcap") && stderr.contains("not an MCAP file"),
        "{stderr}"
    );

    // The magic and the start of a header, then nothing: a recording cut short.
    let cut = dir.join("cut.mcap");
    std::fs::write(
        &cut,
        b"\x89MCAP0\r\n\x01\x20\x00\x00\x00\x00\x00\x00\x00\x04",
    )
    .unwrap();
    let out = export(&[ros2, &cut, &dir.join("c")]);
    assert!(!out.status.success());
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("cut.mcap") && stderr.contains("damaged or unfinished"),
        "{stderr}"
    );
    assert!(!dir.join("c").exists());

    // An existing OUT is left alone without --force.
    let existing = dir.join("existing");
    std::fs::create_dir_all(&existing).unwrap();
    std::fs::write(existing.join("metadata.yaml"), "mine").unwrap();
    let out = export(&[ros2, &garbage, &existing]);
    assert!(!out.status.success());
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("refusing to replace") && stderr.contains("--force"),
        "{stderr}"
    );
    assert_eq!(
        std::fs::read_to_string(existing.join("metadata.yaml")).unwrap(),
        "mine"
    );

    // The format is required.
    let out = export(&[&garbage, &dir.join("d")]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("--ros2"),
        "{}",
        text(&out.stderr)
    );

    let _ = std::fs::remove_dir_all(&dir);
}
