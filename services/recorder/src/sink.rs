//! Writing samples to the MCAP file: one channel per topic, JSON messages, plant time as the
//! log time.

use std::collections::{BTreeMap, VecDeque};
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use shared_types::Topics;

use crate::channel::{Channel, Sample};
use crate::json;
use crate::schema::{schema, MESSAGE_ENCODING, SCHEMA_ENCODING};

/// The JSON form of one sample, as stored.
pub(crate) fn encode(sample: &Sample) -> Vec<u8> {
    // Serialising these plain values into memory cannot fail: every map key is a string and
    // no number written is non-finite (see `json`).
    json::to_json(sample.message()).unwrap_or_default()
}

/// How many recent states the clock remembers for looking up the stamp of the state a
/// command answers. Commands arrive within a few cycles of their state; this covers seconds.
const REMEMBERED_STATES: usize = 4096;

/// Plant time as the recorder knows it: the stamps of recent states by `seq`.
#[derive(Debug, Default)]
struct PlantClock {
    recent: VecDeque<(u64, u64)>,
}

impl PlantClock {
    fn observe(&mut self, seq: u64, stamp_ns: u64) {
        match self.recent.back() {
            // The plant's last state repeats the number of the state before it.
            Some(&(last, _)) if seq == last => {
                self.recent.pop_back();
            }
            // A restarted plant counts from 0 again: forget the old numbering.
            Some(&(last, _)) if seq < last => self.recent.clear(),
            _ => {}
        }
        if self.recent.len() == REMEMBERED_STATES {
            self.recent.pop_front();
        }
        self.recent.push_back((seq, stamp_ns));
    }

    /// The stamp of state `seq` if remembered, else that of the newest state (0 before any).
    fn stamp_of(&self, seq: u64) -> u64 {
        match self.recent.binary_search_by_key(&seq, |&(s, _)| s) {
            Ok(index) => self.recent[index].1,
            Err(_) => self.latest(),
        }
    }

    fn latest(&self) -> u64 {
        self.recent.back().map_or(0, |&(_, stamp)| stamp)
    }
}

/// What a recording holds, per channel.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecordingStats {
    /// The file written.
    pub path: PathBuf,
    /// Messages written per channel (every channel present, zero if none came).
    pub counts: BTreeMap<Channel, u64>,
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

    /// Messages written on all channels.
    pub fn total(&self) -> u64 {
        self.counts.values().sum()
    }
}

/// An open recording.
pub(crate) struct McapSink {
    writer: Writer<BufWriter<File>>,
    ids: BTreeMap<Channel, u16>,
    clock: PlantClock,
    last_state_seq: Option<u64>,
    stats: RecordingStats,
}

impl McapSink {
    /// Create `path` and declare every channel of `instance`.
    pub(crate) fn create(path: &Path, instance: &str) -> Result<Self> {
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
        let topics = Topics::new(instance);
        let mut ids = BTreeMap::new();
        for channel in Channel::ALL {
            let schema_text = serde_json::to_vec(&schema(channel))?;
            let schema_id =
                writer.add_schema(channel.schema_name(), SCHEMA_ENCODING, &schema_text)?;
            let metadata = BTreeMap::from([("leaf".to_string(), channel.leaf().to_string())]);
            let id = writer.add_channel(
                schema_id,
                &channel.topic(&topics),
                MESSAGE_ENCODING,
                &metadata,
            )?;
            ids.insert(channel, id);
        }
        writer.write_metadata(&Metadata {
            name: "pushstack".to_string(),
            metadata: BTreeMap::from([
                ("instance".to_string(), instance.to_string()),
                ("topic_prefix".to_string(), topics.prefix.clone()),
                (
                    "time".to_string(),
                    "log times are plant time, ns since the plant started".to_string(),
                ),
            ]),
        })?;
        Ok(Self {
            writer,
            ids,
            clock: PlantClock::default(),
            last_state_seq: None,
            stats: RecordingStats {
                path: path.to_path_buf(),
                counts: Channel::ALL.into_iter().map(|c| (c, 0)).collect(),
                ..Default::default()
            },
        })
    }

    /// The log time and MCAP sequence number of `sample`. Stamped messages carry plant time;
    /// a command or a report takes the stamp of the state it refers to, an action the newest
    /// state's.
    fn time_of(&mut self, sample: &Sample) -> (u64, u64) {
        match sample {
            Sample::State(s) => {
                self.observe_state(s.seq, s.stamp_ns);
                (s.stamp_ns, s.seq)
            }
            Sample::Objects(o) => (o.stamp_ns, o.seq),
            Sample::Link(l) => (l.stamp_ns, l.seq),
            Sample::Command(c) => (self.clock.stamp_of(c.answers_state), c.seq),
            Sample::Action(a) => (self.clock.latest(), a.seq),
            Sample::Status(s) => (
                self.clock.stamp_of(s.state_seq),
                self.stats.count(Channel::ActionStatus),
            ),
        }
    }

    fn observe_state(&mut self, seq: u64, stamp_ns: u64) {
        self.clock.observe(seq, stamp_ns);
        if let Some(last) = self.last_state_seq {
            if seq > last + 1 {
                self.stats.states_lost += seq - last - 1;
            }
        }
        self.last_state_seq = Some(seq);
        self.stats.plant_time_ns = Some(match self.stats.plant_time_ns {
            Some((first, _)) => (first, stamp_ns),
            None => (stamp_ns, stamp_ns),
        });
    }

    pub(crate) fn write(&mut self, sample: &Sample) -> Result<()> {
        let channel = sample.channel();
        let (log_time, sequence) = self.time_of(sample);
        let header = MessageHeader {
            channel_id: self.ids[&channel],
            // MCAP sequence numbers are 32-bit; they only help viewers spot gaps.
            sequence: sequence as u32,
            log_time,
            publish_time: log_time,
        };
        self.writer
            .write_to_known_channel(&header, &encode(sample))
            .with_context(|| format!("cannot write to {}", self.stats.path.display()))?;
        *self.stats.counts.entry(channel).or_insert(0) += 1;
        Ok(())
    }

    /// Close the current chunk and hand it to the file system, so that a recorder killed
    /// later still leaves everything up to here readable.
    pub(crate) fn flush(&mut self) -> Result<()> {
        self.writer
            .flush()
            .with_context(|| format!("cannot flush {}", self.stats.path.display()))
    }

    /// Write the summary and the footer and close the file.
    pub(crate) fn finish(mut self) -> Result<RecordingStats> {
        let path = self.stats.path.clone();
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
        self.stats.bytes = file.metadata().map(|m| m.len()).unwrap_or(0);
        Ok(self.stats)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_take_the_stamp_of_the_state_they_answer() {
        let mut clock = PlantClock::default();
        for seq in 0..10 {
            clock.observe(seq, 1_000 + seq * 1_000_000);
        }
        assert_eq!(clock.stamp_of(3), 3_001_000);
        // Unknown: the newest state's stamp.
        assert_eq!(clock.stamp_of(99), 9_001_000);
        // A repeated number (the plant's last state) replaces the stamp.
        clock.observe(9, 9_500_000);
        assert_eq!(clock.stamp_of(9), 9_500_000);
        assert_eq!(clock.recent.len(), 10);
        // A restarted plant counts from 0 again.
        clock.observe(0, 5);
        assert_eq!(clock.stamp_of(3), 5);
        assert_eq!(clock.latest(), 5);
    }

    #[test]
    fn the_clock_remembers_a_bounded_number_of_states() {
        let mut clock = PlantClock::default();
        for seq in 0..(REMEMBERED_STATES as u64 * 2) {
            clock.observe(seq, seq);
        }
        assert_eq!(clock.recent.len(), REMEMBERED_STATES);
    }
}
