//! A recording as a rosbag2 bag: the directory `ros2 bag record` would have written had it
//! subscribed to the bridge's topics at rate 0, so that `ros2 bag play` replays the run and
//! Foxglove opens it with its ROS 2 decoders.
//!
//! The messages are the bridge's own ([`ros2_msgs::relay`] at rate 0: every cycle, none
//! decimated), stamped on the wall clock of the recording (the first state's log time), and
//! written as rosbag2's MCAP storage writes them: profile `ros2`, one `ros2msg` schema per
//! type, CDR messages logged and published at their stamps, the offered QoS profiles on each
//! channel, and the bag's metadata both in the file (the `rosbag2` metadata record) and beside
//! it (`metadata.yaml`, format version [`METADATA_VERSION`]).

mod metadata;

use std::collections::BTreeMap;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{bail, ensure, Context, Result};
use recorder::{Channel, Run};
use ros2_msgs::relay::{Incoming, Outgoing, Relay};
use ros2_msgs::{Frames, RosTopic};

pub use metadata::{qos_profiles, BagMetadata, TopicInfo};

/// The storage plugin the bag is written for.
pub const STORAGE_IDENTIFIER: &str = "mcap";
/// The version of the metadata format, as rosbag2 writes it since Jazzy.
pub const METADATA_VERSION: u32 = 9;
/// The bag's metadata file, in the bag directory.
pub const METADATA_FILE: &str = "metadata.yaml";
/// How the messages are serialised.
pub const SERIALIZATION_FORMAT: &str = "cdr";
/// How the schemas are written.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// The MCAP profile of ROS 2 bags.
pub const PROFILE: &str = "ros2";
/// The name of the MCAP metadata record that holds the bag's metadata.
pub const METADATA_RECORD: &str = "rosbag2";

/// How to export.
#[derive(Debug, Clone)]
pub struct Options {
    /// The ROS 2 namespace of the topics and prefix of the tf frames, as the bridge's.
    pub namespace: String,
    /// Replace the bag's files in an existing directory.
    pub force: bool,
}

impl Default for Options {
    fn default() -> Self {
        Self {
            namespace: "/pushstack".into(),
            force: false,
        }
    }
}

/// A bag written.
#[derive(Debug, Clone)]
pub struct Bag {
    /// `OUT/metadata.yaml`.
    pub metadata_path: PathBuf,
    /// `OUT/<name>_0.mcap`.
    pub storage_path: PathBuf,
    /// What the metadata says.
    pub metadata: BagMetadata,
}

/// The objects' names in scene order, from the task attached to the recording (none without
/// one).
pub fn object_names(run: &Run, source: &Path) -> Result<Vec<String>> {
    let Some(text) = &run.task else {
        return Ok(Vec::new());
    };
    let source = PathBuf::from(format!(
        "{} (attached {})",
        source.display(),
        recorder::TASK_ATTACHMENT
    ));
    let task = shared_types::schema::parse_task(text, &source, None)
        .map_err(|e| anyhow::anyhow!("the task attached to the recording: {e}"))?;
    Ok(task.scene().object_names())
}

/// The run's messages in the order the bridge would have seen them live, cycle by cycle:
/// each cycle's object poses, its state (with its wall-clock log time), the command that
/// answers it, the actions sent after it and the reports and diagnostics of that cycle.
/// Recording order alone would do but for the recorder's batching, which may log a burst of
/// states before the commands that answer them.
pub fn in_cycle_order(run: &Run) -> Result<Vec<Incoming<'_>>> {
    let lengths = [
        (Channel::RobotState, run.states.len()),
        (Channel::TwistCommand, run.commands.len()),
        (Channel::ActionCommand, run.actions.len()),
        (Channel::ActionStatus, run.statuses.len()),
        (Channel::ObjectPoses, run.object_poses.len()),
        (Channel::LinkDiagnostics, run.link_diagnostics.len()),
        (Channel::JointState, run.joint_states.len()),
    ];
    for (channel, length) in lengths {
        let logged = run.log.iter().filter(|(c, _)| *c == channel).count();
        ensure!(
            logged == length,
            "the run logs {logged} messages on {} but holds {length}",
            channel.schema_name()
        );
    }
    let first_seq = run.states.first().map_or(0, |s| s.seq);
    let mut newest_seq: Option<u64> = None;
    let mut next: BTreeMap<Channel, usize> = BTreeMap::new();
    let mut keyed: Vec<((u64, u8), Incoming<'_>)> = Vec::with_capacity(run.log.len());
    for &(channel, wall_ns) in &run.log {
        let index = next.entry(channel).or_default();
        let i = *index;
        *index += 1;
        keyed.push(match channel {
            Channel::ObjectPoses => {
                let objects = &run.object_poses[i];
                ((objects.seq, 0), Incoming::Objects(objects))
            }
            Channel::RobotState => {
                let state = &run.states[i];
                newest_seq = Some(state.seq);
                ((state.seq, 1), Incoming::State(state, wall_ns))
            }
            Channel::TwistCommand => {
                let command = &run.commands[i];
                ((command.answers_state, 2), Incoming::Command(command))
            }
            Channel::ActionCommand => (
                (newest_seq.unwrap_or(first_seq), 3),
                Incoming::Action(&run.actions[i]),
            ),
            Channel::ActionStatus => {
                let status = &run.statuses[i];
                ((status.state_seq, 4), Incoming::Status(status))
            }
            Channel::LinkDiagnostics => {
                let link = &run.link_diagnostics[i];
                ((link.seq, 5), Incoming::Link(link))
            }
            Channel::JointState => {
                let joints = &run.joint_states[i];
                ((joints.seq, 6), Incoming::Joints(joints))
            }
        });
    }
    // Stable: messages of one cycle and kind keep their recorded order.
    keyed.sort_by_key(|(key, _)| *key);
    Ok(keyed.into_iter().map(|(_, message)| message).collect())
}

/// Every ROS 2 message of the run, through the bridge's relay at rate 0 (every cycle).
pub fn messages(run: &Run, frames: Frames) -> Result<Vec<Outgoing>> {
    let mut relay = Relay::new(frames, 0.0);
    let mut out = Vec::new();
    for message in in_cycle_order(run)? {
        relay.on(message, &mut out);
    }
    Ok(out)
}

/// The bag directory `out` may be written: it must not exist, unless `force` (then the bag's
/// files in it are replaced).
pub fn check_out(out: &Path, force: bool) -> Result<()> {
    if out.exists() {
        if !out.is_dir() {
            bail!("{} exists and is not a directory", out.display());
        }
        if !force {
            bail!(
                "refusing to replace {} (give --force to replace the bag's files in it)",
                out.display()
            );
        }
    }
    Ok(())
}

/// The storage file's name in bag directory `out`: `<name>_0.mcap`, as rosbag2 names it.
pub fn storage_file_name(out: &Path) -> String {
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .filter(|n| !n.is_empty() && n != "." && n != "..")
        .unwrap_or_else(|| "rosbag2".into());
    format!("{name}_0.mcap")
}

/// Write `run` as a rosbag2 bag in directory `out`; `source` names the recording in errors.
pub fn export(run: &Run, source: &Path, out: &Path, options: &Options) -> Result<Bag> {
    if let Some(issue) = shared_types::robot::ros2_namespace_issue(&options.namespace) {
        bail!("--namespace {issue}");
    }
    check_out(out, options.force)?;
    ensure!(
        !run.states.is_empty(),
        "{} holds no robot state: nothing to export",
        source.display()
    );
    let frames = Frames::new(&options.namespace, &object_names(run, source)?);
    let messages = messages(run, frames)?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let file_name = storage_file_name(out);
    let storage_path = out.join(&file_name);
    let metadata = BagMetadata::of(&messages, &options.namespace, &file_name);
    write_storage(&storage_path, &messages, &metadata)
        .with_context(|| format!("cannot write {}", storage_path.display()))?;
    let metadata_path = out.join(METADATA_FILE);
    std::fs::write(&metadata_path, metadata.to_file())
        .with_context(|| format!("cannot write {}", metadata_path.display()))?;
    Ok(Bag {
        metadata_path,
        storage_path,
        metadata,
    })
}

/// The MCAP file, as rosbag2's MCAP storage writes it.
fn write_storage(path: &Path, messages: &[Outgoing], metadata: &BagMetadata) -> Result<()> {
    let file = File::create(path)?;
    let mut writer = mcap::WriteOptions::new()
        .profile(PROFILE)
        .library(format!("pushstack {}", env!("CARGO_PKG_VERSION")))
        .compression(Some(mcap::Compression::Zstd))
        .create(BufWriter::new(file))?;
    let mut schemas: BTreeMap<String, u16> = BTreeMap::new();
    let mut channels: BTreeMap<String, u16> = BTreeMap::new();
    for topic in &metadata.topics {
        let schema_id = match schemas.get(&topic.type_name) {
            Some(id) => *id,
            None => {
                let text = ros2_msgs::schema::schema(&topic.type_name)?;
                let id = writer.add_schema(&topic.type_name, SCHEMA_ENCODING, text.as_bytes())?;
                schemas.insert(topic.type_name.clone(), id);
                id
            }
        };
        let channel_metadata = BTreeMap::from([(
            "offered_qos_profiles".to_string(),
            qos_profiles(topic.qos, 0),
        )]);
        let id = writer.add_channel(
            schema_id,
            &topic.name,
            SERIALIZATION_FORMAT,
            &channel_metadata,
        )?;
        channels.insert(topic.name.clone(), id);
    }
    for message in messages {
        let name = message.topic().name(&metadata.namespace);
        let ns = message.stamp().nanos();
        let header = mcap::records::MessageHeader {
            channel_id: channels[&name],
            sequence: 0,
            log_time: ns,
            publish_time: ns,
        };
        let data = message.encode()?;
        writer.write_to_known_channel(&header, &data)?;
    }
    writer.write_metadata(&mcap::records::Metadata {
        name: METADATA_RECORD.into(),
        metadata: BTreeMap::from([("serialized_metadata".to_string(), metadata.to_record())]),
    })?;
    writer.finish()?;
    writer.into_inner().flush()?;
    Ok(())
}

/// The topics of the table that the bag can hold (those the stack publishes), in its order.
pub fn outgoing_topics() -> impl Iterator<Item = RosTopic> {
    RosTopic::ALL
        .into_iter()
        .filter(|t| t.direction() == ros2_msgs::topics::Direction::Out)
}

#[cfg(test)]
mod tests;
