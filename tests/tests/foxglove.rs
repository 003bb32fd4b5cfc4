//! Foxglove, recorded and live, checked by independent readers: the Python `mcap` package with
//! the protobuf schemas the recording itself carries, and a small client of Foxglove's
//! WebSocket protocol (the `websockets` package) against `run --foxglove`.

mod common;

use shared_types::messages::LAYOUT_VERSION;

use std::path::Path;
use std::process::Command;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use common::{python, scratch, LiveRun};
use serde_json::Value;

fn unix_now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64
}

/// Run one of the tests' Python scripts; its standard output is one JSON object.
fn python_json(script: &str, args: &[&str]) -> Value {
    let script = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("python")
        .join(script);
    let output = Command::new(python::interpreter())
        .arg(&script)
        .args(args)
        .output()
        .expect("run python");
    assert!(
        output.status.success(),
        "{} failed:\n{}",
        script.display(),
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).unwrap_or_else(|e| {
        panic!(
            "{} printed no JSON ({e}):\n{}",
            script.display(),
            String::from_utf8_lossy(&output.stdout)
        )
    })
}

#[test]
fn a_recording_holds_the_3d_view_with_epoch_times_stable_topics_and_its_task() {
    let _alone = common::alone_on_the_machine();
    let dir = scratch("foxglove-recorded");
    let recording = dir.join("push.mcap");
    let before = unix_now_ns();
    // On the wall clock, and ended by Ctrl-C once the tool has touched the table: a recorder
    // that keeps up (however loaded the machine) and a run with a force to show.
    let mut run = LiveRun::start(
        "foxglove-recorded",
        &[
            "--clock",
            "realtime",
            "--record",
            recording.to_str().unwrap(),
        ],
    );
    let touched = run.wait_for_line("reach done", Duration::from_secs(20));
    common::signal(run.child.id() as i32, libc::SIGINT);
    let (code, stdout) = run.finish();
    assert!(touched.is_some(), "{stdout}");
    assert!(!stdout.contains("incomplete"), "{stdout}");
    assert!(code.is_some(), "{stdout}");
    let after = unix_now_ns();
    let found = python_json("check_recording.py", &[recording.to_str().unwrap()]);
    println!("channels: {:#}", found["channels"]);

    // Stable topic names with the schemas Foxglove knows.
    let channels = &found["channels"];
    for (topic, schema, encoding) in [
        ("/pushstack/scene", "foxglove.SceneUpdate", "protobuf"),
        (
            "/pushstack/transforms",
            "foxglove.FrameTransforms",
            "protobuf",
        ),
        ("/pushstack/robot_state", "pushstack.RobotState.v{}", "json"),
        (
            "/pushstack/twist_command",
            "pushstack.TwistCommand.v{}",
            "json",
        ),
    ] {
        let schema = schema.replace("{}", &LAYOUT_VERSION.to_string());
        assert_eq!(channels[topic]["schema"], schema, "{topic}");
        assert_eq!(channels[topic]["message_encoding"], encoding, "{topic}");
    }
    assert_eq!(channels["/pushstack/scene"]["schema_encoding"], "protobuf");
    let instance = found["metadata"]["pushstack"]["instance"]
        .as_str()
        .expect("the instance is in the metadata");
    assert!(
        channels
            .as_object()
            .unwrap()
            .keys()
            .all(|t| !t.contains(instance)),
        "no topic names the instance"
    );

    // The scene shows the table, the goal, the tool, every object and the force.
    let task = shared_types::schema::default_task();
    let mut expected = vec!["table".to_string(), "goal".into(), "tool".into()];
    for object in &task.scene().objects {
        expected.push(recorder::object_frame(&object.name));
    }
    expected.push("force".into());
    assert_eq!(found["scene_ids"], serde_json::json!(expected));
    assert!(
        found["force_arrows"].as_u64().unwrap() > 0,
        "a push shows a force"
    );
    let frames = found["frames"].as_array().unwrap();
    assert!(frames.contains(&serde_json::json!(["world", "tcp"])));
    let object = recorder::object_frame(&task.scene().objects[0].name);
    assert!(frames.contains(&serde_json::json!(["world", object])));
    assert_eq!(found["frames_timestamps_match"], true);

    // Log times are the wall clock, in order, the plant's spacing kept.
    for topic in [
        "/pushstack/scene",
        "/pushstack/transforms",
        "/pushstack/robot_state",
    ] {
        let times = &found["log_times"][topic];
        let first = times["first"].as_u64().unwrap();
        assert!(first >= before && first <= after, "{topic}: {first}");
        assert_eq!(times["monotonic"], true, "{topic}");
    }
    // The log times keep the plant's own spacing: the span of the states' log times is the
    // span of their plant times.
    let state_times = &found["log_times"]["/pushstack/robot_state"];
    let span = state_times["last"].as_u64().unwrap() - state_times["first"].as_u64().unwrap();
    let stamp = |state: &str| found[state]["stamp_ns"].as_u64().unwrap();
    assert_eq!(span, stamp("last_state") - stamp("first_state"));
    assert_eq!(stamp("first_state"), 0);
    // The view is brought up to date every VIEW_PERIOD_NS of plant time, and at the end.
    let scenes = found["messages"]["/pushstack/scene"].as_u64().unwrap();
    let expected_scenes = span / recorder::VIEW_PERIOD_NS + 2;
    assert!(
        scenes.abs_diff(expected_scenes) <= 1,
        "{scenes} scenes for {span} ns"
    );

    // The task travels with the recording...
    let attached = &found["attachments"][recorder::TASK_ATTACHMENT];
    assert_eq!(attached["media_type"], "application/toml");
    let text = attached["text"].as_str().unwrap();
    let parsed = shared_types::schema::parse_task(text, Path::new("attached"), None).unwrap();
    assert_eq!(parsed.task, task.task);

    // ...so that `plot` draws the goal without --task: the very figures it draws with it.
    let exe = common::supervisor_exe();
    let plot = |out: &Path, task: Option<&str>| {
        let mut command = Command::new(&exe);
        command.arg("plot").arg(&recording).arg("--out").arg(out);
        if let Some(task) = task {
            command.args(["--task", task]);
        }
        let output = command.output().unwrap();
        assert!(output.status.success(), "{output:?}");
    };
    let task_file = dir.join("task.toml");
    std::fs::write(&task_file, shared_types::schema::DEFAULT_TASK_TOML).unwrap();
    plot(&dir.join("attached"), None);
    plot(&dir.join("given"), Some(task_file.to_str().unwrap()));
    for figure in plots::figure_paths(&dir.join("attached"), "push") {
        let given = dir.join("given").join(figure.file_name().unwrap());
        assert_eq!(
            std::fs::read(&figure).unwrap(),
            std::fs::read(&given).unwrap(),
            "{}",
            figure.display()
        );
    }
}

#[test]
fn the_live_server_serves_robot_states_and_the_scene_to_a_websocket_client() {
    let _alone = common::alone_on_the_machine();
    // The virtual environment first: made on a fresh machine, it takes longer than the run.
    python::interpreter();
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let address = format!("127.0.0.1:{port}");
    let started = unix_now_ns();
    let run = LiveRun::start(
        "foxglove-live",
        &["--clock", "realtime", "--foxglove", &address],
    );
    let found = python_json(
        "foxglove_client.py",
        &[&format!("ws://{address}"), "50", "20"],
    );
    common::signal(run.child.id() as i32, libc::SIGINT);
    let (code, _) = run.finish();
    assert!(code.is_some(), "the supervisor ended on SIGINT");

    assert_eq!(found["subprotocol"], "foxglove.sdk.v1");
    let channels = &found["channels"];
    assert_eq!(
        channels["/pushstack/scene"]["schema"], "foxglove.SceneUpdate",
        "{found:#}"
    );
    assert_eq!(
        channels["/pushstack/transforms"]["schema"],
        "foxglove.FrameTransforms"
    );
    assert_eq!(
        channels["/pushstack/robot_state"]["schema"],
        format!("pushstack.RobotState.v{LAYOUT_VERSION}")
    );
    let states = found["states"].as_array().unwrap();
    assert_eq!(states.len(), 50, "{found:#}");
    println!("live channels: {:#}", found["channels"]);
    let mut last_seq = None;
    for entry in states {
        let log_time = entry["log_time"].as_u64().unwrap();
        assert!(log_time >= started, "log times are the wall clock");
        let seq = entry["state"]["seq"].as_u64().unwrap();
        assert!(last_seq.is_none_or(|last| seq > last), "states in order");
        last_seq = Some(seq);
        assert!(entry["state"]["tcp_pose"]["position"]["z"].is_number());
    }
    let scenes = found["scenes"].as_array().unwrap();
    assert!(!scenes.is_empty(), "{found:#}");
    assert!(scenes[0]["ids"]
        .as_array()
        .unwrap()
        .contains(&serde_json::json!("table")));
}
