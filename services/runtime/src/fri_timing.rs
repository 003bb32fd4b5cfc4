//! Per-cycle timestamps of the FRI loop, one log on each side of the UDP link, kept in memory
//! and written once at the end as [`crate::timing`] does for the simulated plant's loop.
//!
//! The emulated KRC logs when each measurement (MSR) left and when its answer (CMD) arrived;
//! the remote (the FRI driver, or the bench's bare FRI remote) logs when it received the
//! measurement, answered it, published the state, and when the controller's command for that
//! state was read. Both sides stamp `CLOCK_MONOTONIC`, so the two logs line up by the MSR's
//! sequence number and their differences are valid across processes.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{bail, Context, Result};

/// A record of plain u64 columns, written to and read from CSV.
pub trait Columns: Copy + Default {
    /// The CSV header, the column names in order.
    const HEADER: &'static str;
    /// Number of columns.
    const WIDTH: usize;
    /// The columns, in [`Self::HEADER`] order.
    fn to_row(&self) -> Vec<u64>;
    /// From exactly [`Self::WIDTH`] columns.
    fn from_row(row: &[u64]) -> Self;
}

/// One cycle as the emulated KRC saw it. 0 means "did not happen".
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct KrcCycle {
    /// The measurement's `sendSeqCount` (the wire's u16).
    pub seq: u64,
    /// When the measurement was handed to the kernel.
    pub msr_sent_ns: u64,
    /// When the kernel received the answer, if one came within the cycle (the KRC's judge).
    pub cmd_received_ns: u64,
    /// The quality the measurement reported (0 unacceptable .. 3 perfect).
    pub quality: u64,
    /// 1 in command mode, 0 in monitor mode.
    pub commanding: u64,
    /// Fallbacks to monitor mode so far.
    pub fallbacks: u64,
}

impl Columns for KrcCycle {
    const HEADER: &'static str = "seq,msr_sent_ns,cmd_received_ns,quality,commanding,fallbacks";
    const WIDTH: usize = 6;
    fn to_row(&self) -> Vec<u64> {
        vec![
            self.seq,
            self.msr_sent_ns,
            self.cmd_received_ns,
            self.quality,
            self.commanding,
            self.fallbacks,
        ]
    }
    fn from_row(r: &[u64]) -> Self {
        Self {
            seq: r[0],
            msr_sent_ns: r[1],
            cmd_received_ns: r[2],
            quality: r[3],
            commanding: r[4],
            fallbacks: r[5],
        }
    }
}

/// One measurement as the remote handled it. 0 means "did not happen" (the bare remote
/// publishes nothing and has no controller).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RemoteCycle {
    /// The measurement's `sendSeqCount`.
    pub msr_seq: u64,
    /// When the remote had the measurement (read from the socket).
    pub received_ns: u64,
    /// When its answer had been sent.
    pub answered_ns: u64,
    /// When the robot state of this cycle was published.
    pub published_ns: u64,
    /// When the controller read that state (its command's echo).
    pub state_received_ns: u64,
    /// When the controller sent the command answering it.
    pub command_sent_ns: u64,
    /// When the remote read that command (at a later measurement).
    pub command_read_ns: u64,
    /// When the remote looked for a new command in this cycle: the deadline of the previous
    /// cycle's command.
    pub read_ns: u64,
}

impl Columns for RemoteCycle {
    const HEADER: &'static str = "msr_seq,received_ns,answered_ns,published_ns,\
                                  state_received_ns,command_sent_ns,command_read_ns,read_ns";
    const WIDTH: usize = 8;
    fn to_row(&self) -> Vec<u64> {
        vec![
            self.msr_seq,
            self.received_ns,
            self.answered_ns,
            self.published_ns,
            self.state_received_ns,
            self.command_sent_ns,
            self.command_read_ns,
            self.read_ns,
        ]
    }
    fn from_row(r: &[u64]) -> Self {
        Self {
            msr_seq: r[0],
            received_ns: r[1],
            answered_ns: r[2],
            published_ns: r[3],
            state_received_ns: r[4],
            command_sent_ns: r[5],
            command_read_ns: r[6],
            read_ns: r[7],
        }
    }
}

/// A preallocated log of `capacity` records, filled in order.
#[derive(Debug, Clone)]
pub struct Log<T> {
    records: Vec<T>,
    len: usize,
    /// Records that did not fit.
    pub overflow: u64,
}

impl<T: Columns> Log<T> {
    /// A log for `capacity` records, every page touched now rather than on the cyclic path.
    pub fn with_capacity(capacity: usize) -> Self {
        let mut records = Vec::with_capacity(capacity);
        records.resize(capacity, T::default());
        Self {
            records,
            len: 0,
            overflow: 0,
        }
    }

    /// The record at `index`, if within the capacity (counted as an overflow otherwise);
    /// the log's length grows to include it.
    pub fn at(&mut self, index: usize) -> Option<&mut T> {
        match self.records.get_mut(index) {
            Some(record) => {
                self.len = self.len.max(index + 1);
                Some(record)
            }
            None => {
                self.overflow += 1;
                None
            }
        }
    }

    /// The record at `index` if it was already started (no overflow counted).
    pub fn existing(&mut self, index: usize) -> Option<&mut T> {
        self.records[..self.len].get_mut(index)
    }

    /// The records so far.
    pub fn records(&self) -> &[T] {
        &self.records[..self.len]
    }

    /// The log as CSV.
    pub fn to_csv(&self) -> String {
        let mut out = String::with_capacity(self.len * 16 * T::WIDTH + T::HEADER.len() + 1);
        out.push_str(T::HEADER);
        out.push('\n');
        for record in self.records() {
            let row: Vec<String> = record.to_row().iter().map(u64::to_string).collect();
            let _ = writeln!(out, "{}", row.join(","));
        }
        out
    }

    /// Write the log to `path`.
    pub fn write(&self, path: &Path) -> Result<()> {
        std::fs::write(path, self.to_csv())
            .with_context(|| format!("cannot write the timing log {}", path.display()))
    }
}

/// Parse a log written by [`Log::write`].
pub fn parse_csv<T: Columns>(text: &str) -> Result<Vec<T>> {
    let mut lines = text.lines();
    if lines.next() != Some(T::HEADER) {
        bail!(
            "not a timing log of this kind (expected the header `{}`)",
            T::HEADER
        );
    }
    lines
        .enumerate()
        .map(|(n, line)| {
            let row: Vec<u64> = line
                .split(',')
                .map(str::parse)
                .collect::<Result<_, _>>()
                .with_context(|| format!("timing log line {}: `{line}`", n + 2))?;
            if row.len() != T::WIDTH {
                bail!(
                    "timing log line {}: expected {} fields: `{line}`",
                    n + 2,
                    T::WIDTH
                );
            }
            Ok(T::from_row(&row))
        })
        .collect()
}

/// Read a log file.
pub fn read<T: Columns>(path: &Path) -> Result<Vec<T>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the timing log {}", path.display()))?;
    parse_csv(&text).with_context(|| path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn both_logs_round_trip_through_csv() {
        let mut krc = Log::<KrcCycle>::with_capacity(2);
        krc.at(1).unwrap().msr_sent_ns = 5;
        assert!(krc.at(2).is_none());
        assert_eq!(krc.overflow, 1);
        let parsed: Vec<KrcCycle> = parse_csv(&krc.to_csv()).unwrap();
        assert_eq!(parsed.len(), 2);
        assert_eq!(parsed[1].msr_sent_ns, 5);

        let mut remote = Log::<RemoteCycle>::with_capacity(4);
        assert!(remote.existing(0).is_none(), "nothing started yet");
        *remote.at(0).unwrap() = RemoteCycle {
            msr_seq: 7,
            read_ns: 8,
            ..Default::default()
        };
        remote.existing(0).unwrap().command_read_ns = 9;
        let parsed: Vec<RemoteCycle> = parse_csv(&remote.to_csv()).unwrap();
        assert_eq!(parsed, vec![remote.records()[0]]);
    }

    #[test]
    fn a_log_of_another_kind_or_shape_is_refused() {
        let krc = Log::<KrcCycle>::with_capacity(1).to_csv();
        assert!(parse_csv::<RemoteCycle>(&krc).is_err());
        let short = format!("{}\n1,2\n", KrcCycle::HEADER);
        let err = parse_csv::<KrcCycle>(&short).unwrap_err().to_string();
        assert!(err.contains("line 2"), "{err}");
        let junk = format!("{}\n1,2,x,4,5,6\n", KrcCycle::HEADER);
        assert!(parse_csv::<KrcCycle>(&junk).is_err());
    }
}
