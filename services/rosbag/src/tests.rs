use super::*;
use ros2_msgs::standard::WrenchStamped;
use shared_types::{ActionCommand, ActionStatus, ObjectPoses, RobotState, TwistCommand};

/// Wall-clock ns of the first state's log.
const WALL0: u64 = 1_700_000_000_123_000_000;

/// A run of `n` states at 1 kHz, each answered by a command, with object poses, one action
/// sent before the first state and its start report; the recorder logged the states in
/// bursts of 100 before their commands, as it may.
fn run(n: u64) -> Run {
    let mut run = Run::default();
    run.actions.push(ActionCommand {
        seq: 1,
        ..Default::default()
    });
    run.log.push((Channel::ActionCommand, WALL0 - 5_000_000));
    for burst in (0..n).collect::<Vec<_>>().chunks(100) {
        for &seq in burst {
            let mut state = RobotState {
                seq,
                stamp_ns: 1_000_000 * seq,
                wrench_frame: 1,
                ..Default::default()
            };
            state.wrench.force = [seq as f64, -1.0, 2.5];
            run.states.push(state);
            run.log.push((Channel::RobotState, WALL0 + seq * 1_000_000));
            let mut objects = ObjectPoses {
                seq,
                count: 1,
                ..Default::default()
            };
            objects.poses[0].position = [0.5, 0.0, 0.02];
            run.object_poses.push(objects);
            run.log
                .push((Channel::ObjectPoses, WALL0 + seq * 1_000_000));
        }
        for &seq in burst {
            run.commands.push(TwistCommand {
                answers_state: seq,
                ..Default::default()
            });
            run.log
                .push((Channel::TwistCommand, WALL0 + seq * 1_000_000 + 900_000));
        }
    }
    run.statuses.push(ActionStatus {
        action_seq: 1,
        state_seq: 3,
        ..Default::default()
    });
    run.log.push((Channel::ActionStatus, WALL0 + 4_000_000));
    run
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("rosbag-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn every_cycle_is_in_the_bag_stamped_on_the_recording_s_wall_clock() {
    let run = run(250);
    let messages = messages(&run, Frames::new("/pushstack", &["box".into()])).unwrap();
    let count = |topic: RosTopic| messages.iter().filter(|m| m.topic() == topic).count();
    for topic in [
        RosTopic::Wrench,
        RosTopic::TcpPose,
        RosTopic::Tf,
        RosTopic::RobotState,
        RosTopic::TwistCommand,
        RosTopic::TwistCommandFull,
    ] {
        assert_eq!(count(topic), 250, "{topic:?}");
    }
    assert_eq!(count(RosTopic::ActionCommand), 1);
    assert_eq!(count(RosTopic::ActionStatus), 1);
    // Every command carries its own state's stamp, though logged in bursts after them.
    for message in &messages {
        if let Outgoing::Command(command) = message {
            let seq = command.message.answers_state;
            assert_eq!(
                command.header.stamp.nanos(),
                WALL0 + seq * 1_000_000,
                "command answering {seq}"
            );
        }
    }
    // The action sent before the first state is stamped with it, the report with its state.
    let stamp_of = |topic: RosTopic| {
        messages
            .iter()
            .find(|m| m.topic() == topic)
            .unwrap()
            .stamp()
            .nanos()
    };
    assert_eq!(stamp_of(RosTopic::ActionCommand), WALL0);
    assert_eq!(stamp_of(RosTopic::ActionStatus), WALL0 + 3_000_000);
    // Every state's tf has the tool and the object of the same cycle.
    let Outgoing::Tf(tf) = messages.iter().find(|m| m.topic() == RosTopic::Tf).unwrap() else {
        unreachable!()
    };
    assert_eq!(tf.transforms.len(), 2);
    assert_eq!(tf.transforms[1].child_frame_id, "pushstack/box");
    // In time order.
    assert!(messages
        .windows(2)
        .all(|w| w[0].stamp().nanos() <= w[1].stamp().nanos()));
}

#[test]
fn a_run_whose_log_does_not_match_its_messages_is_refused() {
    let mut run = run(3);
    run.log.pop();
    let err = in_cycle_order(&run).unwrap_err();
    assert!(format!("{err}").contains("ActionStatus"), "{err}");
}

#[test]
fn metadata_is_rosbag2_s_version_9() {
    let run = run(10);
    let messages = messages(&run, Frames::new("/lab", &[])).unwrap();
    let metadata = BagMetadata::of(&messages, "/lab", "bag_0.mcap");
    assert_eq!(metadata.starting_time_ns, WALL0);
    assert_eq!(metadata.duration_ns, 9_000_000);
    assert_eq!(metadata.message_count(), 10 * 6 + 2);
    let names: Vec<&str> = metadata.topics.iter().map(|t| t.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "/lab/wrench",
            "/lab/tcp_pose",
            "/lab/twist_command",
            "/tf",
            "/lab/robot_state",
            "/lab/twist_command/full",
            "/lab/action_command",
            "/lab/action_status",
        ]
    );
    let yaml = metadata.to_file();
    let expected_head = format!(
        "rosbag2_bagfile_information:\n  version: 9\n  storage_identifier: mcap\n  duration:\n    nanoseconds: 9000000\n  starting_time:\n    nanoseconds_since_epoch: {WALL0}\n  message_count: 62\n  topics_with_message_count:\n    - topic_metadata:\n        name: /lab/wrench\n        type: geometry_msgs/msg/WrenchStamped\n        serialization_format: cdr\n        offered_qos_profiles:\n          - history: keep_last\n            depth: 10\n            reliability: reliable\n            durability: volatile\n            deadline:\n              sec: 9223372036\n              nsec: 854775807\n"
    );
    assert!(yaml.starts_with(&expected_head), "{yaml}");
    assert!(yaml.contains(
        "        name: /lab/action_status\n        type: pushstack_msgs/msg/ActionStatus\n        serialization_format: cdr\n        offered_qos_profiles:\n          - history: keep_last\n            depth: 100\n            reliability: reliable\n            durability: transient_local\n"
    ));
    assert!(yaml.contains("        type_description_hash: \"\"\n      message_count: 10\n"));
    assert!(yaml
        .contains("  relative_file_paths:\n    - bag_0.mcap\n  files:\n    - path: bag_0.mcap\n"));
    assert!(
        yaml.ends_with("  custom_data: ~\n  ros_distro: \"\"\n"),
        "{yaml}"
    );
    // The record in the MCAP file is the same, one level up.
    assert!(metadata
        .to_record()
        .starts_with("version: 9\nstorage_identifier: mcap\n"));
}

#[test]
fn the_mcap_file_is_laid_out_as_rosbag2_s_storage_writes_it() {
    let dir = temp_dir("layout");
    let out = dir.join("run_bag");
    let bag = export(&run(20), Path::new("run.mcap"), &out, &Options::default()).unwrap();
    assert_eq!(bag.storage_path, out.join("run_bag_0.mcap"));
    assert_eq!(bag.metadata_path, out.join("metadata.yaml"));
    let bytes = std::fs::read(&bag.storage_path).unwrap();

    let header = mcap::read::LinearReader::new(&bytes)
        .unwrap()
        .find_map(|r| match r.unwrap() {
            mcap::records::Record::Header(h) => Some(h),
            _ => None,
        })
        .unwrap();
    assert_eq!(header.profile, "ros2");

    let summary = mcap::Summary::read(&bytes).unwrap().unwrap();
    assert_eq!(summary.channels.len(), bag.metadata.topics.len());
    // One schema per type.
    let mut types: Vec<&str> = bag
        .metadata
        .topics
        .iter()
        .map(|t| t.type_name.as_str())
        .collect();
    types.sort();
    types.dedup();
    assert_eq!(summary.schemas.len(), types.len());
    for channel in summary.channels.values() {
        assert_eq!(channel.message_encoding, "cdr");
        let schema = channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "ros2msg");
        assert_eq!(
            std::str::from_utf8(&schema.data).unwrap(),
            ros2_msgs::schema::schema(&schema.name).unwrap()
        );
        let topic = bag
            .metadata
            .topics
            .iter()
            .find(|t| t.name == channel.topic)
            .unwrap();
        assert_eq!(schema.name, topic.type_name);
        assert_eq!(
            channel.metadata["offered_qos_profiles"],
            qos_profiles(topic.qos, 0)
        );
        assert!(channel.metadata["offered_qos_profiles"].starts_with("- history: keep_last\n"));
    }
    let stats = summary.stats.as_ref().unwrap();
    assert_eq!(stats.message_count, bag.metadata.message_count());

    let mut wrenches = 0;
    for message in mcap::MessageStream::new(&bytes).unwrap() {
        let message = message.unwrap();
        assert_eq!(message.log_time, message.publish_time);
        if message.channel.topic == "/pushstack/wrench" {
            let wrench: WrenchStamped = ros2_msgs::decode(&message.data).unwrap();
            assert_eq!(wrench.header.stamp.nanos(), message.log_time);
            assert_eq!(message.log_time, WALL0 + wrenches * 1_000_000);
            assert_eq!(wrench.wrench.force.x, wrenches as f64);
            assert_eq!(wrench.header.frame_id, "pushstack/tool");
            wrenches += 1;
        }
    }
    assert_eq!(wrenches, 20);

    // The bag's metadata, in the file too.
    let record = summary
        .metadata_indexes
        .iter()
        .map(|index| mcap::read::metadata(&bytes, index).unwrap())
        .find(|m| m.name == "rosbag2")
        .unwrap();
    assert_eq!(
        record.metadata["serialized_metadata"],
        bag.metadata.to_record()
    );
    assert_eq!(
        std::fs::read_to_string(&bag.metadata_path).unwrap(),
        bag.metadata.to_file()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_existing_bag_is_replaced_only_with_force() {
    let dir = temp_dir("force");
    let out = dir.join("bag");
    export(&run(5), Path::new("run.mcap"), &out, &Options::default()).unwrap();
    let err = export(&run(5), Path::new("run.mcap"), &out, &Options::default()).unwrap_err();
    assert!(format!("{err}").contains("--force"), "{err}");
    let forced = Options {
        force: true,
        ..Default::default()
    };
    let bag = export(&run(7), Path::new("run.mcap"), &out, &forced).unwrap();
    assert_eq!(bag.metadata.topics[0].message_count, 7);
    let file = dir.join("file");
    std::fs::write(&file, b"x").unwrap();
    let err = export(&run(5), Path::new("run.mcap"), &file, &forced).unwrap_err();
    assert!(format!("{err}").contains("not a directory"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_run_without_states_or_with_a_bad_namespace_is_refused() {
    let dir = temp_dir("empty");
    let err = export(
        &Run::default(),
        Path::new("empty.mcap"),
        &dir.join("bag"),
        &Options::default(),
    )
    .unwrap_err();
    assert!(format!("{err}").contains("no robot state"), "{err}");
    let bad = Options {
        namespace: "pushstack".into(),
        ..Default::default()
    };
    let err = export(&run(2), Path::new("run.mcap"), &dir.join("bag"), &bad).unwrap_err();
    assert!(format!("{err}").contains("--namespace"), "{err}");
    assert!(!dir.join("bag").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
