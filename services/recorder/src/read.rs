//! Loading a recording back into the stack's message types.

use std::path::Path;

use anyhow::{bail, Context, Result};
use shared_types::{
    ActionCommand, ActionStatus, JointState, LinkDiagnostics, ObjectPoses, RobotState, TwistCommand,
};

use crate::channel::Channel;
use crate::json;
use crate::schema::MESSAGE_ENCODING;
use crate::sink::{METADATA_NAME, TASK_ATTACHMENT};

/// A recorded run, message by message in the order recorded.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Run {
    /// The instance recorded, if the file names it.
    pub instance: Option<String>,
    /// The task of the run as attached (TOML, its scene inline), if the file holds it.
    pub task: Option<String>,
    /// One per plant cycle, in `seq` order.
    pub states: Vec<RobotState>,
    /// The controller's commands.
    pub commands: Vec<TwistCommand>,
    /// The supervisor's actions.
    pub actions: Vec<ActionCommand>,
    /// The controller's reports on them.
    pub statuses: Vec<ActionStatus>,
    /// Ground truth, when the plant is simulated.
    pub object_poses: Vec<ObjectPoses>,
    /// Link health, when a hardware driver ran.
    pub link_diagnostics: Vec<LinkDiagnostics>,
    /// The arm's joints, when a hardware driver ran.
    pub joint_states: Vec<JointState>,
    /// Every message above in the order recorded: its channel and its wall-clock log time,
    /// ns. The n-th entry of a channel is the n-th message of that channel's list.
    pub log: Vec<(Channel, u64)>,
}

impl Run {
    /// Plant time of state `seq`, ns, if that state was recorded.
    pub fn stamp_of(&self, seq: u64) -> Option<u64> {
        // States are recorded in seq order; a restarted plant would break that, so fall back
        // to a scan.
        match self.states.binary_search_by_key(&seq, |s| s.seq) {
            Ok(index) => Some(self.states[index].stamp_ns),
            Err(_) => self
                .states
                .iter()
                .find(|s| s.seq == seq)
                .map(|s| s.stamp_ns),
        }
    }

    /// The action numbered `seq`, if recorded.
    pub fn action(&self, seq: u64) -> Option<&ActionCommand> {
        self.actions.iter().find(|a| a.seq == seq)
    }
}

/// Load the recording at `path`. Channels are recognised by their schema name, so that any
/// instance's recording reads alike; channels of other kinds are skipped.
pub fn read_run(path: impl AsRef<Path>) -> Result<Run> {
    let path = path.as_ref();
    parse_run(&read_bytes(path)?)
        .with_context(|| format!("cannot load the recording {}", path.display()))
}

/// The bytes of the file at `path`, the path named if it cannot be read.
fn read_bytes(path: &Path) -> Result<Vec<u8>> {
    std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))
}

/// Refuses what does not start as an MCAP file.
fn check_magic(bytes: &[u8]) -> Result<()> {
    if !bytes.starts_with(mcap::MAGIC) {
        bail!("not an MCAP file (it does not start with MCAP's magic bytes)");
    }
    Ok(())
}

fn parse_run(bytes: &[u8]) -> Result<Run> {
    check_magic(bytes)?;
    let mut run = Run::default();
    let stream = mcap::MessageStream::new(bytes).context("not an MCAP file")?;
    for message in stream {
        let message = message.context("damaged or unfinished MCAP file")?;
        let channel = message.channel.as_ref();
        let Some(kind) = channel
            .schema
            .as_ref()
            .and_then(|schema| Channel::from_schema_name(&schema.name))
        else {
            continue;
        };
        if channel.message_encoding != MESSAGE_ENCODING {
            bail!(
                "channel `{}` is encoded as `{}`, expected `{MESSAGE_ENCODING}`",
                channel.topic,
                channel.message_encoding
            );
        }
        let data = message.data.as_ref();
        let decoded = match kind {
            Channel::RobotState => json::from_json(data).map(|m| run.states.push(m)),
            Channel::TwistCommand => json::from_json(data).map(|m| run.commands.push(m)),
            Channel::ActionCommand => json::from_json(data).map(|m| run.actions.push(m)),
            Channel::ActionStatus => json::from_json(data).map(|m| run.statuses.push(m)),
            Channel::ObjectPoses => json::from_json(data).map(|m| run.object_poses.push(m)),
            Channel::LinkDiagnostics => json::from_json(data).map(|m| run.link_diagnostics.push(m)),
            Channel::JointState => json::from_json(data).map(|m| run.joint_states.push(m)),
        };
        decoded.with_context(|| {
            format!(
                "message {} on `{}` is not a valid {}",
                message.sequence,
                channel.topic,
                kind.schema_name()
            )
        })?;
        run.log.push((kind, message.log_time));
    }
    run.instance = instance_of(bytes);
    run.task = task_of(bytes)?;
    Ok(run)
}

/// The task attached to the recording, if any. Read record by record rather than from the
/// summary, so that a recording cut short (no summary) gives it too. Chunks are passed over
/// without being decompressed.
fn task_of(bytes: &[u8]) -> Result<Option<String>> {
    let records = mcap::read::LinearReader::new_with_options(
        bytes,
        mcap::read::Options::IgnoreEndMagic.into(),
    )
    .context("not an MCAP file")?;
    for record in records {
        let Ok(record) = record else {
            // The messages were read already: a damaged tail leaves no task to find.
            return Ok(None);
        };
        match record {
            mcap::records::Record::Attachment { header, data, .. }
                if header.name == TASK_ATTACHMENT =>
            {
                let text = String::from_utf8(data.into_owned())
                    .context("the attached task is not UTF-8 text")?;
                return Ok(Some(text));
            }
            mcap::records::Record::DataEnd(_) => return Ok(None),
            _ => {}
        }
    }
    Ok(None)
}

/// How many robot states a finished recording holds, from its summary's statistics (no message
/// is decoded, so this is cheap after a long run).
pub fn recorded_state_count(path: impl AsRef<Path>) -> Result<u64> {
    let path = path.as_ref();
    state_count(&read_bytes(path)?)
        .with_context(|| format!("cannot count the states in {}", path.display()))
}

fn state_count(bytes: &[u8]) -> Result<u64> {
    check_magic(bytes)?;
    let summary = mcap::Summary::read(bytes)
        .context("not an MCAP file")?
        .context("the recording has no summary: it was not finished")?;
    let stats = summary
        .stats
        .context("the recording's summary has no statistics")?;
    let wanted = Channel::RobotState.schema_name();
    Ok(summary
        .channels
        .values()
        .filter(|c| c.schema.as_ref().is_some_and(|s| s.name == wanted))
        .map(|c| {
            stats
                .channel_message_counts
                .get(&c.id)
                .copied()
                .unwrap_or(0)
        })
        .sum())
}

/// The instance named in the recording's metadata, if any.
fn instance_of(bytes: &[u8]) -> Option<String> {
    let summary = mcap::Summary::read(bytes).ok()??;
    summary.metadata_indexes.iter().find_map(|index| {
        let metadata = mcap::read::metadata(bytes, index).ok()?;
        (metadata.name == METADATA_NAME)
            .then(|| metadata.metadata.get("instance").cloned())
            .flatten()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn garbage_is_refused_with_the_file_named() {
        let dir = std::env::temp_dir().join(format!("recorder-read-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("garbage.mcap");
        std::fs::write(&path, b"this is not an mcap file").unwrap();
        let err = read_run(&path).unwrap_err();
        assert!(format!("{err:#}").contains("garbage.mcap"), "{err:#}");
        assert!(format!("{err:#}").contains("not an MCAP file"), "{err:#}");
        let missing = read_run(dir.join("missing.mcap")).unwrap_err();
        assert!(format!("{missing:#}").contains("missing.mcap"));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn stamps_are_found_by_seq() {
        let run = Run {
            states: (0..5)
                .map(|seq| RobotState {
                    seq,
                    stamp_ns: seq * 10,
                    ..Default::default()
                })
                .collect(),
            ..Default::default()
        };
        assert_eq!(run.stamp_of(3), Some(30));
        assert_eq!(run.stamp_of(7), None);
    }
}
