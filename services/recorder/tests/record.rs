//! Recording a synthetic stack: the test publishes every topic itself, as the plant, the
//! controller and the supervisor would, and checks the file with the `mcap` crate directly.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread;
use std::time::Duration;

use recorder::{Channel, Out, RecordingStats};
use runtime::ipc::{node, Outbox, TopicKind};
use shared_types::{
    status, ActionCommand, ActionKind, ActionOutcome, ActionStatus, EndReason, Frame, ObjectPoses,
    Pose, RobotState, Topics, Twist, TwistCommand, Wrench,
};

const CYCLE_NS: u64 = 1_000_000;

fn instance(tag: &str) -> String {
    format!("recorder-test-{tag}-{}", std::process::id())
}

fn scratch(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(instance(tag));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Start recording `instance` on a thread; returns once its subscriptions are open.
fn start_recorder(
    instance: &str,
    out: &Path,
    stop: Arc<AtomicBool>,
) -> thread::JoinHandle<anyhow::Result<RecordingStats>> {
    let (inst, path) = (instance.to_string(), out.to_path_buf());
    let handle =
        thread::spawn(move || recorder::record(&inst, &path, || stop.load(Ordering::SeqCst)));
    assert!(recorder::wait_until_ready(instance, Duration::from_secs(10)).unwrap());
    handle
}

/// A plant, a controller and a supervisor in one: the publishing ends of every topic.
struct Stack {
    states: Outbox<RobotState>,
    commands: Outbox<TwistCommand>,
    actions: Outbox<ActionCommand>,
    statuses: Outbox<ActionStatus>,
    objects: Outbox<ObjectPoses>,
}

impl Stack {
    fn open(node: &iceoryx2::node::Node<runtime::ipc::Service>, instance: &str) -> Self {
        let t = Topics::new(instance);
        Self {
            states: Outbox::open(node, &t.robot_state(), TopicKind::Cyclic).unwrap(),
            commands: Outbox::open(node, &t.twist_command(), TopicKind::Cyclic).unwrap(),
            actions: Outbox::open(node, &t.action_command(), TopicKind::Ordered).unwrap(),
            statuses: Outbox::open(node, &t.action_status(), TopicKind::Ordered).unwrap(),
            objects: Outbox::open(node, &t.object_poses(), TopicKind::Cyclic).unwrap(),
        }
    }
}

/// A state that looks like a push: the TCP moves along y, the wrench has sensor noise.
fn state(seq: u64, noise: &mut u64) -> RobotState {
    let t = seq as f64 * 1e-3;
    let mut jitter = || {
        *noise = noise
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (*noise >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    RobotState {
        seq,
        stamp_ns: seq * CYCLE_NS,
        tcp_pose: Pose {
            position: [0.04, -0.1 + 0.02 * t, 0.001],
            orientation: [0.0, 0.0, (0.01 * t).sin(), (0.01 * t).cos()],
        },
        tcp_twist: Twist {
            linear: [0.0, 0.02, 0.0],
            angular: [0.0, 0.0, 0.0],
        },
        wrench: Wrench {
            force: [0.1 * jitter(), -5.0 + 0.2 * jitter(), 2.0 + 0.1 * jitter()],
            torque: [0.001 * jitter(), 0.001 * jitter(), 0.05 + 0.002 * jitter()],
        },
        wrench_frame: Frame::Tool as u32,
        status: status::SIMULATED,
        applied_command_seq: seq.checked_sub(1).unwrap_or(u64::MAX),
        ..Default::default()
    }
}

fn objects(state: &RobotState) -> ObjectPoses {
    let mut o = ObjectPoses {
        seq: state.seq,
        stamp_ns: state.stamp_ns,
        count: 1,
        ..Default::default()
    };
    o.poses[0].position = [0.0, state.tcp_pose.position[1] + 0.15, 0.025];
    o
}

fn command(seq: u64, answers: u64, action_seq: u64) -> TwistCommand {
    TwistCommand {
        seq,
        answers_state: answers,
        action_seq,
        twist: Twist {
            linear: [-0.001 * (answers % 7) as f64, 0.02, 0.0],
            angular: [0.0, 0.0, 0.0],
        },
        frame: Frame::Tool as u32,
        flags: 0,
        ..Default::default()
    }
}

/// What the synthetic run sent.
#[derive(Default)]
struct Sent {
    states: Vec<RobotState>,
    commands: Vec<TwistCommand>,
    actions: Vec<ActionCommand>,
    statuses: Vec<ActionStatus>,
    objects: Vec<ObjectPoses>,
}

/// Publish `cycles` cycles at about `per_ms` cycles per millisecond, with three actions, each
/// reported started and done. If `shut_down`, end as the plant does: its last state repeats
/// the last cycle's number, held still and flagged SHUTTING_DOWN.
fn run_stack(stack: &Stack, cycles: u64, per_ms: u64, shut_down: bool) -> Sent {
    let kinds = [ActionKind::Reach, ActionKind::Translate, ActionKind::Push];
    let phase_length = cycles / kinds.len() as u64;
    let mut sent = Sent::default();
    let mut noise = 7;
    for seq in 0..cycles {
        let index = (seq / phase_length).min(kinds.len() as u64 - 1);
        let action_seq = index + 1;
        if seq % phase_length == 0 && seq / phase_length < kinds.len() as u64 {
            let action = ActionCommand {
                seq: action_seq,
                kind: kinds[index as usize] as u32,
                ..Default::default()
            };
            stack.actions.send(action).unwrap();
            sent.actions.push(action);
            let started = ActionStatus {
                action_seq,
                state_seq: seq,
                outcome: ActionOutcome::Started as u32,
                ..Default::default()
            };
            stack.statuses.send(started).unwrap();
            sent.statuses.push(started);
        }
        let s = state(seq, &mut noise);
        stack.states.send(s).unwrap();
        sent.states.push(s);
        let o = objects(&s);
        stack.objects.send(o).unwrap();
        sent.objects.push(o);
        let c = command(seq + 1, seq, action_seq);
        stack.commands.send(c).unwrap();
        sent.commands.push(c);
        if (seq + 1) % phase_length == 0 {
            let done = ActionStatus {
                action_seq,
                state_seq: seq,
                outcome: ActionOutcome::Done as u32,
                reason: EndReason::SupportContact as u32,
                max_force: 5.5,
                ..Default::default()
            };
            stack.statuses.send(done).unwrap();
            sent.statuses.push(done);
        }
        if (seq + 1) % per_ms == 0 {
            thread::sleep(Duration::from_millis(1));
        }
    }
    if shut_down {
        let mut last = *sent.states.last().expect("at least one cycle");
        last.status |= status::SHUTTING_DOWN | status::HOLDING;
        stack.states.send(last).unwrap();
        sent.states.push(last);
    }
    sent
}

struct FileContents {
    /// topic -> (schema name, schema encoding, schema JSON (null if not JSON), message encoding)
    channels: BTreeMap<String, (String, String, serde_json::Value, String)>,
    /// topic -> (log time, JSON (null if not JSON)) per message, in file order
    messages: BTreeMap<String, Vec<(u64, serde_json::Value)>>,
    summary: mcap::Summary,
}

fn read_with_mcap(path: &Path) -> FileContents {
    let bytes = std::fs::read(path).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a finished file has a summary");
    let mut channels = BTreeMap::new();
    for channel in summary.channels.values() {
        let schema = channel.schema.as_ref().expect("every channel has a schema");
        channels.insert(
            channel.topic.clone(),
            (
                schema.name.clone(),
                schema.encoding.clone(),
                if schema.encoding == "jsonschema" {
                    serde_json::from_slice(&schema.data).unwrap()
                } else {
                    serde_json::Value::Null
                },
                channel.message_encoding.clone(),
            ),
        );
    }
    let mut messages: BTreeMap<String, Vec<(u64, serde_json::Value)>> = BTreeMap::new();
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        let value = if message.channel.message_encoding == "json" {
            serde_json::from_slice(&message.data).unwrap()
        } else {
            serde_json::Value::Null
        };
        messages
            .entry(message.channel.topic.clone())
            .or_default()
            .push((message.log_time, value));
    }
    FileContents {
        channels,
        messages,
        summary,
    }
}

#[test]
fn a_recording_holds_every_message_sent_with_its_schema() {
    let inst = instance("all");
    let dir = scratch("all");
    let out = dir.join("run.mcap");
    let before = std::time::SystemTime::now();
    let recording = start_recorder(&inst, &out, Arc::new(AtomicBool::new(false)));

    let node = node("plant", &inst).unwrap();
    let stack = Stack::open(&node, &inst);
    const CYCLES: u64 = 3000;
    // Ten times real time, like a lockstep plant.
    let sent = run_stack(&stack, CYCLES, 10, true);
    // The recorder stops by itself at the plant's last state.
    let stats = recording.join().unwrap().unwrap();
    assert_eq!(stats.states_lost, 0);
    // One state per cycle plus the plant's last.
    assert_eq!(stats.count(Channel::RobotState), CYCLES + 1);
    assert_eq!(stats.count(Channel::TwistCommand), CYCLES);
    assert_eq!(stats.count(Channel::ActionCommand), 3);
    assert_eq!(stats.count(Channel::ActionStatus), 6);
    assert_eq!(stats.count(Channel::ObjectPoses), CYCLES);
    assert_eq!(stats.count(Channel::LinkDiagnostics), 0);
    assert_eq!(stats.count(Channel::JointState), 0);
    assert_eq!(stats.plant_time_ns, Some((0, (CYCLES - 1) * CYCLE_NS)));
    assert_eq!(stats.bytes, std::fs::metadata(&out).unwrap().len());
    println!(
        "{} bytes for {:.1} simulated seconds: {:.0} kB per simulated second",
        stats.bytes,
        CYCLES as f64 * 1e-3,
        stats.bytes as f64 / (CYCLES as f64 * 1e-3) / 1e3
    );

    let after = std::time::SystemTime::now();
    let file = read_with_mcap(&out);
    let topic = |channel: Channel| Out::Topic(channel).topic();
    let expected: Vec<(String, &str)> = Channel::ALL
        .into_iter()
        .map(|c| (topic(c), c.schema_name()))
        .collect();
    // The stack's topics and the 3D view's scene and frames.
    assert_eq!(file.channels.len(), expected.len() + 2);
    assert_eq!(file.channels["/pushstack/scene"].0, "foxglove.SceneUpdate");
    assert_eq!(file.channels["/pushstack/scene"].3, "protobuf");
    for (topic, schema_name) in &expected {
        let (name, encoding, schema, message_encoding) = &file.channels[topic];
        assert_eq!(name, schema_name);
        assert_eq!(encoding, "jsonschema");
        assert_eq!(message_encoding, "json");
        assert_eq!(schema["type"], "object");
        assert_eq!(schema["title"], *schema_name);
    }
    let robot_state_schema = &file.channels[&topic(Channel::RobotState)].2;
    assert_eq!(
        robot_state_schema["properties"]["wrench"]["properties"]["force"]["properties"]["z"]
            ["type"],
        "number"
    );

    // One state per cycle, no gaps, logged at the wall clock's reading at plant time zero
    // plus plant time.
    let states = &file.messages[&topic(Channel::RobotState)];
    assert_eq!(states.len() as u64, CYCLES + 1);
    let zero = states[0].0;
    let unix_ns = |t: std::time::SystemTime| {
        t.duration_since(std::time::UNIX_EPOCH).unwrap().as_nanos() as u64
    };
    assert!(zero >= unix_ns(before) && zero <= unix_ns(after), "{zero}");
    for (i, (log_time, value)) in states[..CYCLES as usize].iter().enumerate() {
        assert_eq!(value["seq"], i as u64);
        assert_eq!(*log_time - zero, i as u64 * CYCLE_NS);
    }
    assert_eq!(states.last().unwrap().1["seq"], CYCLES - 1);
    assert_eq!(states[0].1["applied_command_seq"], -1);
    assert_eq!(states[10].1["wrench_frame_name"], "tool");
    assert_eq!(
        states.last().unwrap().1["status_flags"]["shutting_down"],
        true
    );
    // A command is logged at the time of the state it answers.
    let commands = &file.messages[&topic(Channel::TwistCommand)];
    assert_eq!(commands.len() as u64, CYCLES);
    for (log_time, value) in commands {
        let answers = value["answers_state"].as_u64().unwrap();
        assert_eq!(*log_time - zero, answers * CYCLE_NS);
    }
    let statuses = &file.messages[&topic(Channel::ActionStatus)];
    assert_eq!(statuses.len(), 6);
    assert_eq!(statuses[1].1["outcome_name"], "done");
    assert_eq!(statuses[1].0 - zero, (CYCLES / 3 - 1) * CYCLE_NS);
    assert_eq!(
        file.messages[&topic(Channel::ActionCommand)][2].1["kind_name"],
        "push"
    );
    assert_eq!(
        file.messages[&topic(Channel::ObjectPoses)].len() as u64,
        CYCLES
    );
    // The 3D view, every VIEW_PERIOD_NS of plant time and at the last state.
    let scenes = &file.messages["/pushstack/scene"];
    let period = recorder::VIEW_PERIOD_NS / CYCLE_NS;
    assert_eq!(scenes.len() as u64, CYCLES.div_ceil(period) + 1);
    assert_eq!(scenes[1].0 - zero, recorder::VIEW_PERIOD_NS);
    assert_eq!(
        stats.views,
        scenes.len() as u64 * 2 + CYCLES.div_ceil(period)
    );
    let stats_record = file.summary.stats.expect("statistics");
    assert_eq!(stats_record.message_count, stats.total());

    // The typed reader gives back exactly what was sent.
    let run = recorder::read_run(&out).unwrap();
    assert_eq!(run.instance.as_deref(), Some(inst.as_str()));
    assert_eq!(run.states, sent.states);
    assert_eq!(run.commands, sent.commands);
    assert_eq!(run.actions, sent.actions);
    assert_eq!(run.statuses, sent.statuses);
    assert_eq!(run.object_poses, sent.objects);
    assert!(run.link_diagnostics.is_empty());
    assert!(run.joint_states.is_empty());

    // One CSV per topic, a header and one row per message.
    let csv_dir = dir.join("csv");
    let files = recorder::export_csv(&run, &csv_dir, "run").unwrap();
    assert_eq!(files, recorder::csv_paths(&csv_dir, "run"));
    assert_eq!(files.len(), Channel::ALL.len());
    let rows = |channel: Channel| -> Vec<String> {
        std::fs::read_to_string(recorder::csv_path(&csv_dir, "run", channel))
            .unwrap()
            .lines()
            .map(str::to_string)
            .collect()
    };
    let state_rows = rows(Channel::RobotState);
    assert_eq!(state_rows.len() as u64, CYCLES + 2);
    let header: Vec<&str> = state_rows[0].split(',').collect();
    assert_eq!(&header[..3], ["time_s", "seq", "stamp_ns"]);
    let fy = header.iter().position(|h| *h == "wrench.force.y").unwrap();
    let row_5: Vec<&str> = state_rows[6].split(',').collect();
    assert_eq!(row_5.len(), header.len());
    assert_eq!(row_5[1], "5");
    assert_eq!(
        row_5[fy].parse::<f64>().unwrap(),
        sent.states[5].wrench.force[1]
    );
    assert_eq!(rows(Channel::TwistCommand).len() as u64, CYCLES + 1);
    assert_eq!(rows(Channel::ActionCommand).len(), 4);
    assert_eq!(rows(Channel::ActionStatus).len(), 7);
    let object_rows = rows(Channel::ObjectPoses);
    assert!(object_rows[0].contains("poses.0.position.y"));
    assert!(!object_rows[0].contains("poses.1."));
    assert_eq!(rows(Channel::LinkDiagnostics).len(), 1);
    let joint_rows = rows(Channel::JointState);
    assert_eq!(joint_rows.len(), 1);
    assert!(joint_rows[0].starts_with("time_s,seq,stamp_ns,position.a1,"));
    assert!(joint_rows[0].ends_with(",external_torque.a7"));

    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_stop_request_finishes_the_file() {
    let inst = instance("stop");
    let dir = scratch("stop");
    let out = dir.join("stopped.mcap");
    let stop = Arc::new(AtomicBool::new(false));
    let recording = start_recorder(&inst, &out, stop.clone());

    let node = node("plant", &inst).unwrap();
    let stack = Stack::open(&node, &inst);
    let sent = run_stack(&stack, 300, 10, false);
    // Give the recorder a moment to drain, as a signal would come while the plant runs on.
    thread::sleep(Duration::from_millis(20));
    stop.store(true, Ordering::SeqCst);
    let stats = recording.join().unwrap().unwrap();
    assert_eq!(stats.count(Channel::RobotState), 300);
    assert_eq!(stats.states_lost, 0);

    let file = read_with_mcap(&out);
    assert!(file.summary.stats.is_some());
    let run = recorder::read_run(&out).unwrap();
    assert_eq!(run.states, sent.states);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_unwritable_path_is_reported() {
    let inst = instance("unwritable");
    let err =
        recorder::record(&inst, Path::new("/nonexistent-dir/x/run.mcap"), || true).unwrap_err();
    assert!(
        format!("{err:#}").contains("/nonexistent-dir/x/run.mcap"),
        "{err:#}"
    );
}
