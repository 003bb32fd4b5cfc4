//! The MCAP file: every outgoing channel declared up front, the task attached, the messages
//! as [`crate::out`] derives them.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Attachment, Compression, WriteOptions, Writer};
use shared_types::Topics;

use crate::channel::Channel;
use crate::clock::unix_now_ns;
use crate::out::{Declaration, Out, Stamp};

/// The name of the attachment that holds the task of the run (TOML, its scene inline).
pub const TASK_ATTACHMENT: &str = "task.toml";
/// The name of the recording's metadata record.
pub const METADATA_NAME: &str = "pushstack";

/// What a recording holds, per channel.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecordingStats {
    /// The file written (none when the run was only served live).
    pub path: Option<PathBuf>,
    /// Messages of the stack's topics per channel (every channel present, zero if none came).
    pub counts: BTreeMap<Channel, u64>,
    /// Messages of the 3D view (scene and frames).
    pub views: u64,
    /// Robot states missing from the sequence numbers (lost before they were read); 0 in a
    /// complete recording.
    pub states_lost: u64,
    /// Plant time of the first and the last recorded state, ns.
    pub plant_time_ns: Option<(u64, u64)>,
    /// Size of the finished file, bytes.
    pub bytes: u64,
}

impl RecordingStats {
    /// Messages written on `channel`.
    pub fn count(&self, channel: Channel) -> u64 {
        self.counts.get(&channel).copied().unwrap_or(0)
    }

    /// Messages written on all channels, the 3D view's included.
    pub fn total(&self) -> u64 {
        self.counts.values().sum::<u64>() + self.views
    }
}

/// An open recording.
pub(crate) struct McapSink {
    writer: Writer<BufWriter<File>>,
    ids: BTreeMap<Out, u16>,
    path: PathBuf,
}

impl McapSink {
    /// Create `path`, declare every outgoing channel of `instance` and attach the task text.
    pub(crate) fn create(
        path: &Path,
        instance: &str,
        declarations: &[(Out, Declaration)],
        task: Option<&str>,
    ) -> Result<Self> {
        let file = File::create(path)
            .with_context(|| format!("cannot create the recording {}", path.display()))?;
        let options = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            .library(format!("{} {}", crate::LIBRARY, env!("CARGO_PKG_VERSION")))
            // Compress on the writing thread: extra zstd workers would compete with the
            // stack's processes for the cores.
            .compression_threads(0);
        let mut writer = options
            .create(BufWriter::new(file))
            .with_context(|| format!("cannot start the recording {}", path.display()))?;
        let mut ids = BTreeMap::new();
        for (out, declaration) in declarations {
            let schema = &declaration.schema;
            let schema_id = writer.add_schema(&schema.name, &schema.encoding, &schema.data)?;
            let id = writer.add_channel(
                schema_id,
                &declaration.topic,
                &declaration.message_encoding,
                &declaration.metadata,
            )?;
            ids.insert(*out, id);
        }
        let topics = Topics::new(instance);
        writer.write_metadata(&Metadata {
            name: METADATA_NAME.to_string(),
            metadata: BTreeMap::from([
                ("instance".to_string(), instance.to_string()),
                ("topic_prefix".to_string(), topics.prefix.clone()),
                (
                    "time".to_string(),
                    "log times are UNIX epoch ns: the wall clock at the plant's time zero \
                     plus plant time (each message's stamp_ns)"
                        .to_string(),
                ),
            ]),
        })?;
        if let Some(task) = task {
            // At the start of the file, so that a recording cut short still holds it.
            let now = unix_now_ns();
            writer.attach(&Attachment {
                log_time: now,
                create_time: now,
                name: TASK_ATTACHMENT.to_string(),
                media_type: "application/toml".to_string(),
                data: Cow::Borrowed(task.as_bytes()),
            })?;
        }
        Ok(Self {
            writer,
            ids,
            path: path.to_path_buf(),
        })
    }

    /// The file being written.
    pub(crate) fn path(&self) -> &Path {
        &self.path
    }

    /// Write one message of channel `out`.
    pub(crate) fn write(&mut self, out: Out, stamp: Stamp, data: &[u8]) -> Result<()> {
        let header = MessageHeader {
            channel_id: self.ids[&out],
            sequence: stamp.sequence,
            log_time: stamp.log_time,
            publish_time: stamp.log_time,
        };
        self.writer
            .write_to_known_channel(&header, data)
            .with_context(|| format!("cannot write to {}", self.path.display()))
    }

    /// Close the current chunk and hand it to the file system, so that a recorder killed
    /// later still leaves everything up to here readable.
    pub(crate) fn flush(&mut self) -> Result<()> {
        self.writer
            .flush()
            .with_context(|| format!("cannot flush {}", self.path.display()))
    }

    /// Write the summary and the footer and close the file. Returns its size in bytes.
    pub(crate) fn finish(mut self) -> Result<u64> {
        let path = self.path.clone();
        self.writer
            .finish()
            .with_context(|| format!("cannot finish {}", path.display()))?;
        let file = self
            .writer
            .into_inner()
            .into_inner()
            .map_err(|e| anyhow::anyhow!("cannot write {}: {}", path.display(), e.error()))?;
        file.sync_all()
            .with_context(|| format!("cannot sync {}", path.display()))?;
        Ok(file.metadata().map(|m| m.len()).unwrap_or(0))
    }
}
