//! The ROS 2 forms of the messages: their CDR bytes laid out as ROS 2's IDL mapping lays them,
//! their definitions and schemas complete, and the shipped interface package up to date.

use ros2_msgs::schema::{self, package_files};
use ros2_msgs::standard::{Header, Time, Wrench, WrenchStamped};
use ros2_msgs::{decode, encode, own, Frames, RosMessage, RosTopic, StampClock, Stamped};
use shared_types::describe::Described;
use shared_types::{ObjectPoses, Pose, RobotState};

fn f64_at(bytes: &[u8], at: usize) -> f64 {
    f64::from_le_bytes(bytes[at..at + 8].try_into().unwrap())
}

#[test]
fn a_wrench_stamped_is_laid_out_as_ros_2_lays_it() {
    let message = WrenchStamped {
        header: Header {
            stamp: Time { sec: 7, nanosec: 9 },
            frame_id: "tool".into(),
        },
        wrench: Wrench {
            force: [1.0, 2.0, 3.0].into(),
            torque: [4.0, 5.0, 6.0].into(),
        },
    };
    let bytes = encode(&message).unwrap();
    assert_eq!(
        &bytes[..4],
        &[0, 1, 0, 0],
        "little-endian CDR encapsulation"
    );
    let body = &bytes[4..];
    assert_eq!(i32::from_le_bytes(body[0..4].try_into().unwrap()), 7);
    assert_eq!(u32::from_le_bytes(body[4..8].try_into().unwrap()), 9);
    // A string: its length with the NUL, the bytes, the NUL.
    assert_eq!(u32::from_le_bytes(body[8..12].try_into().unwrap()), 5);
    assert_eq!(&body[12..17], b"tool\0");
    // The doubles align to 8 within the body: 17 rounds up to 24.
    let doubles: Vec<f64> = (0..6).map(|i| f64_at(body, 24 + 8 * i)).collect();
    assert_eq!(doubles, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]);
    assert_eq!(body.len(), 24 + 48);
    let back: WrenchStamped = decode(&bytes).unwrap();
    assert_eq!(back, message);
}

#[test]
fn decoding_refuses_a_big_endian_or_truncated_payload() {
    let bytes = encode(&Time { sec: 1, nanosec: 2 }).unwrap();
    let mut big = bytes.clone();
    big[1] = 0x00; // CDR_BE
    assert!(decode::<Time>(&big)
        .unwrap_err()
        .to_string()
        .contains("not little-endian"));
    assert!(decode::<Time>(&bytes[..2]).is_err());
    assert!(decode::<Time>(&bytes[..6]).is_err(), "a cut body");
}

#[test]
fn the_robot_state_travels_with_every_recorded_field_in_order() {
    let mut state = RobotState {
        seq: 42,
        stamp_ns: 1_500_000,
        wrench_frame: 1,
        status: 5,
        applied_command_seq: 41,
        sent_ns: 999,
        ..Default::default()
    };
    state.tcp_pose.position = [0.1, 0.2, 0.3];
    state.wrench.force = [1.5, -2.5, 3.5];
    let header = Header {
        stamp: Time { sec: 1, nanosec: 0 },
        frame_id: String::new(),
    };
    let bytes = encode(&Stamped {
        header,
        message: state,
    })
    .unwrap();
    let body = &bytes[4..];
    // Header: time (8 bytes), empty string (length 1, the NUL) = 13, padded to 16 for seq.
    assert_eq!(u64::from_le_bytes(body[16..24].try_into().unwrap()), 42);
    assert_eq!(
        u64::from_le_bytes(body[24..32].try_into().unwrap()),
        1_500_000
    );
    assert_eq!(f64_at(body, 32), 0.1, "tcp_pose.position.x");
    // pose (7) and twist (6) doubles, then the wrench.
    assert_eq!(f64_at(body, 32 + 13 * 8), 1.5, "wrench.force.x");
    assert_eq!(f64_at(body, 32 + 14 * 8), -2.5, "wrench.force.y");
    // After the wrench (at 136..184): the frame and status words, the applied command's seq
    // and the four counters, then the protective stop (axis, padding, value, limit).
    assert_eq!(u32::from_le_bytes(body[184..188].try_into().unwrap()), 1);
    assert_eq!(u32::from_le_bytes(body[188..192].try_into().unwrap()), 5);
    assert_eq!(u64::from_le_bytes(body[192..200].try_into().unwrap()), 41);
    // The machine-local send stamp is not part of the ROS 2 form: the body ends with the
    // protective stop.
    assert_eq!(body.len(), 232 + 24, "no trailing machine-local stamp");
}

#[test]
fn definitions_name_their_constants_and_leave_out_local_fields() {
    let text = own::definition(RobotState::RECORD, true);
    assert!(
        text.starts_with("# What the plant measured in one cycle.\n"),
        "{text}"
    );
    for line in [
        "std_msgs/Header header\n",
        "uint64 seq  # Cycle number, +1 per cycle\n",
        "geometry_msgs/Pose tcp_pose",
        "geometry_msgs/Wrench wrench",
        "uint32 WRENCH_FRAME_WORLD=0\n",
        "uint32 WRENCH_FRAME_TOOL=1\n",
        "uint64 APPLIED_COMMAND_SEQ_NONE=18446744073709551615",
        "pushstack_msgs/ProtectiveStop protective_stop",
    ] {
        assert!(text.contains(line), "missing {line:?} in\n{text}");
    }
    assert!(
        !text.contains("sent_ns"),
        "a machine-local stamp in\n{text}"
    );
    let poses = own::definition(ObjectPoses::RECORD, true);
    assert!(poses.contains("geometry_msgs/Pose[<=16] poses"), "{poses}");
    assert!(!poses.contains("reserved"), "padding in\n{poses}");
}

#[test]
fn a_schema_carries_every_type_it_uses_once() {
    let text = schema::schema(WrenchStamped::TYPE).unwrap();
    assert!(text.starts_with("std_msgs/Header header\ngeometry_msgs/Wrench wrench\n"));
    for used in [
        "MSG: std_msgs/Header\n",
        "MSG: builtin_interfaces/Time\n",
        "MSG: geometry_msgs/Wrench\n",
        "MSG: geometry_msgs/Vector3\n",
    ] {
        assert_eq!(text.matches(used).count(), 1, "{used:?} in\n{text}");
    }
    assert!(schema::schema("geometry_msgs/msg/Nothing").is_err());
}

#[test]
fn every_topic_has_a_complete_schema() {
    for topic in RosTopic::ALL {
        let name = topic.type_name();
        let text = schema::schema(&name).unwrap_or_else(|e| panic!("{topic:?}: {e}"));
        for dependency in schema::dependencies(&text) {
            assert!(
                schema::definition_of(&dependency).is_some(),
                "{name} uses {dependency}, which has no definition"
            );
        }
    }
}

#[test]
fn the_pose_twist_and_wrench_are_the_standard_ones() {
    assert_eq!(own::type_name(Pose::RECORD), "geometry_msgs/msg/Pose");
    assert_eq!(
        own::type_name(shared_types::Twist::RECORD),
        "geometry_msgs/msg/Twist"
    );
    assert_eq!(
        own::type_name(shared_types::Wrench::RECORD),
        "geometry_msgs/msg/Wrench"
    );
    assert_eq!(
        own::type_name(shared_types::ProtectiveStop::RECORD),
        "pushstack_msgs/msg/ProtectiveStop"
    );
    assert_eq!(
        Stamped::<RobotState>::type_name(),
        "pushstack_msgs/msg/RobotState"
    );
}

/// The `pushstack_msgs` package in the repository, which ROS 2 workspaces build.
fn package_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../ros2/pushstack_msgs")
}

#[test]
fn the_shipped_interface_package_is_the_generated_one() {
    let dir = package_dir();
    let write = std::env::var_os("PUSHSTACK_WRITE_ROS2").is_some();
    let mut stale = Vec::new();
    for (path, text) in package_files() {
        let file = dir.join(&path);
        if write {
            std::fs::create_dir_all(file.parent().unwrap()).unwrap();
            std::fs::write(&file, &text).unwrap();
        } else if std::fs::read_to_string(&file).ok().as_deref() != Some(text.as_str()) {
            stale.push(path);
        }
    }
    assert!(
        stale.is_empty(),
        "ros2/pushstack_msgs is out of date ({stale:?}): regenerate it with \
         PUSHSTACK_WRITE_ROS2=1 cargo test -p ros2-msgs shipped"
    );
}

#[test]
fn frames_carry_the_namespace_and_stamps_the_plant_spacing() {
    let frames = Frames::new("/pushstack", &["box".into()]);
    assert_eq!(frames.tool, "pushstack/tool");
    assert_eq!(frames.objects, ["pushstack/box"]);
    assert_eq!(frames.of(1), "pushstack/tool");
    assert_eq!(frames.of(0), "world");
    let mut clock = StampClock::default();
    clock.anchor(1_000, 5_000_000_000);
    clock.anchor(0, 0);
    assert_eq!(clock.at(1_000).nanos(), 5_000_000_000, "anchored once");
    assert_eq!(clock.at(2_001_000).nanos(), 5_002_000_000);
}

#[test]
fn topic_names_sit_under_the_namespace_but_tf() {
    assert_eq!(RosTopic::Wrench.name("/pushstack"), "/pushstack/wrench");
    assert_eq!(RosTopic::Wrench.name("/lab2/"), "/lab2/wrench");
    assert_eq!(RosTopic::Tf.name("/pushstack"), "/tf");
}

#[test]
fn the_readme_shows_the_topic_table_as_it_is() {
    let readme = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../README.md"),
    )
    .unwrap();
    let table = ros2_msgs::topics::markdown_table("/pushstack");
    assert!(
        readme.contains(&table),
        "the README's ROS 2 topic table is out of date; it is:\n{table}"
    );
}
