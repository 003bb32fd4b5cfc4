//! The bag's metadata, in rosbag2's YAML form (format version 9: QoS policies by name, the
//! offered profiles as a list).

use ros2_msgs::relay::Outgoing;
use ros2_msgs::topics::Qos;

use crate::{outgoing_topics, METADATA_VERSION, SERIALIZATION_FORMAT, STORAGE_IDENTIFIER};

/// One topic of the bag.
#[derive(Debug, Clone, PartialEq)]
pub struct TopicInfo {
    /// Its full name (`/pushstack/wrench`, `/tf`).
    pub name: String,
    /// Its full type name (`geometry_msgs/msg/WrenchStamped`).
    pub type_name: String,
    /// The profile it is offered with, the bridge's.
    pub qos: Qos,
    /// How many messages it holds.
    pub message_count: u64,
}

/// What `metadata.yaml` says of the bag (one storage file).
#[derive(Debug, Clone, PartialEq)]
pub struct BagMetadata {
    /// The ROS 2 namespace of the topics.
    pub namespace: String,
    /// The earliest message's time, ns since the epoch.
    pub starting_time_ns: u64,
    /// From the earliest message to the latest, ns.
    pub duration_ns: u64,
    /// The topics with messages, in the topic table's order.
    pub topics: Vec<TopicInfo>,
    /// The storage files, relative to the bag directory.
    pub relative_file_paths: Vec<String>,
}

/// The time rmw reports for an infinite duration (`RMW_DURATION_INFINITE`).
const INFINITE: (u64, u64) = (9_223_372_036, 854_775_807);

impl BagMetadata {
    /// The metadata of a bag of `messages` (in time order) on topics under `namespace`,
    /// stored in `file_name`.
    pub fn of(messages: &[Outgoing], namespace: &str, file_name: &str) -> Self {
        let topics = outgoing_topics()
            .filter_map(|topic| {
                let count = messages.iter().filter(|m| m.topic() == topic).count() as u64;
                (count > 0).then(|| TopicInfo {
                    name: topic.name(namespace),
                    type_name: topic.type_name(),
                    qos: topic.qos(),
                    message_count: count,
                })
            })
            .collect();
        let stamps = messages.iter().map(|m| m.stamp().nanos());
        let first = stamps.clone().min().unwrap_or(0);
        let last = stamps.max().unwrap_or(0);
        Self {
            namespace: namespace.to_string(),
            starting_time_ns: first,
            duration_ns: last - first,
            topics,
            relative_file_paths: vec![file_name.to_string()],
        }
    }

    /// Every message of the bag.
    pub fn message_count(&self) -> u64 {
        self.topics.iter().map(|t| t.message_count).sum()
    }

    /// `metadata.yaml`.
    pub fn to_file(&self) -> String {
        format!("rosbag2_bagfile_information:\n{}", self.body(2))
    }

    /// The `serialized_metadata` of the MCAP file's `rosbag2` metadata record.
    pub fn to_record(&self) -> String {
        self.body(0)
    }

    fn body(&self, indent: usize) -> String {
        let mut lines: Vec<String> = vec![
            format!("version: {METADATA_VERSION}"),
            format!("storage_identifier: {STORAGE_IDENTIFIER}"),
            "duration:".into(),
            format!("  nanoseconds: {}", self.duration_ns),
            "starting_time:".into(),
            format!("  nanoseconds_since_epoch: {}", self.starting_time_ns),
            format!("message_count: {}", self.message_count()),
            "topics_with_message_count:".into(),
        ];
        for topic in &self.topics {
            lines.push("  - topic_metadata:".into());
            lines.push(format!("      name: {}", topic.name));
            lines.push(format!("      type: {}", topic.type_name));
            lines.push(format!(
                "      serialization_format: {SERIALIZATION_FORMAT}"
            ));
            lines.push("      offered_qos_profiles:".into());
            lines.extend(qos_profiles(topic.qos, 8).lines().map(str::to_string));
            // Unknown: rosbag2 writes an empty hash when the type has none.
            lines.push("      type_description_hash: \"\"".into());
            lines.push(format!("    message_count: {}", topic.message_count));
        }
        lines.push("compression_format: \"\"".into());
        lines.push("compression_mode: \"\"".into());
        lines.push("relative_file_paths:".into());
        for path in &self.relative_file_paths {
            lines.push(format!("  - {path}"));
        }
        lines.push("files:".into());
        for path in &self.relative_file_paths {
            lines.push(format!("  - path: {path}"));
            lines.push("    starting_time:".into());
            lines.push(format!(
                "      nanoseconds_since_epoch: {}",
                self.starting_time_ns
            ));
            lines.push("    duration:".into());
            lines.push(format!("      nanoseconds: {}", self.duration_ns));
            lines.push(format!("    message_count: {}", self.message_count()));
        }
        lines.push("custom_data: ~".into());
        lines.push("ros_distro: \"\"".into());
        let pad = " ".repeat(indent);
        lines.iter().map(|line| format!("{pad}{line}\n")).collect()
    }
}

/// The offered QoS profiles of a topic (one, the bridge's writer's) as rosbag2 writes them,
/// a YAML list indented by `indent`: in `metadata.yaml` and, at indent 0 and without the
/// final newline, in the MCAP channel's `offered_qos_profiles`.
pub fn qos_profiles(qos: Qos, indent: usize) -> String {
    let (reliable, transient_local, depth) = qos.parts();
    let duration = |name: &str| format!("{name}:\n  sec: {}\n  nsec: {}", INFINITE.0, INFINITE.1);
    let fields = [
        "history: keep_last".to_string(),
        format!("depth: {depth}"),
        format!(
            "reliability: {}",
            if reliable { "reliable" } else { "best_effort" }
        ),
        format!(
            "durability: {}",
            if transient_local {
                "transient_local"
            } else {
                "volatile"
            }
        ),
        duration("deadline"),
        duration("lifespan"),
        "liveliness: automatic".to_string(),
        duration("liveliness_lease_duration"),
        "avoid_ros_namespace_conventions: false".to_string(),
    ]
    .join("\n");
    let pad = " ".repeat(indent);
    fields
        .lines()
        .enumerate()
        .map(|(i, line)| {
            let lead = if i == 0 { "- " } else { "  " };
            format!("{pad}{lead}{line}")
        })
        .collect::<Vec<_>>()
        .join("\n")
}
