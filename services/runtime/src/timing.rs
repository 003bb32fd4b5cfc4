//! Per-cycle timestamps of a real-time loop, kept in memory and written once at the end.
//!
//! The 1 kHz path must not log or allocate, so the plant (and the bench's bare loops) record
//! every cycle into a buffer allocated and touched before the loop starts, indexed by the
//! cycle number. The controller's two stamps travel in its command
//! ([`shared_types::TwistCommand::state_received_ns`], [`shared_types::TwistCommand::sent_ns`]);
//! `CLOCK_MONOTONIC` is the same clock in every process, so differences across processes are
//! valid. At exit the log is written as CSV, one line per cycle, for `supervisor bench`.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{bail, Context, Result};

/// One cycle's timestamps, all `CLOCK_MONOTONIC` ns; 0 means "did not happen".
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct CycleTiming {
    /// When the cycle was scheduled to start (the tick).
    pub tick_ns: u64,
    /// When the loop woke for it.
    pub woke_ns: u64,
    /// When the state of this cycle was published.
    pub state_sent_ns: u64,
    /// When the controller received that state.
    pub state_received_ns: u64,
    /// When the controller sent its answer.
    pub command_sent_ns: u64,
    /// When the plant received the answer.
    pub command_received_ns: u64,
    /// By when the answer had to be there to be applied in this cycle.
    pub deadline_ns: u64,
}

impl CycleTiming {
    /// Whether the answer came by the deadline.
    pub fn on_time(&self) -> bool {
        self.command_received_ns != 0 && self.command_received_ns <= self.deadline_ns
    }
}

const HEADER: &str = "cycle,tick_ns,woke_ns,state_sent_ns,state_received_ns,command_sent_ns,\
                      command_received_ns,deadline_ns";

/// A preallocated log of cycles `0..capacity`.
#[derive(Debug, Clone)]
pub struct TimingLog {
    cycles: Vec<CycleTiming>,
    /// Cycles beyond the capacity (not recorded).
    pub overflow: u64,
}

impl TimingLog {
    /// A log for `capacity` cycles, every page touched now rather than on the 1 kHz path.
    pub fn with_capacity(capacity: usize) -> Self {
        let mut cycles = Vec::with_capacity(capacity);
        // `resize` writes every element (unlike a zeroed allocation, which the kernel maps
        // lazily), so the pages are resident before the loop starts.
        cycles.resize(capacity, CycleTiming::default());
        Self {
            cycles,
            overflow: 0,
        }
    }

    /// The record of `cycle`, if within the capacity (counts an overflow otherwise).
    pub fn cycle(&mut self, cycle: u64) -> Option<&mut CycleTiming> {
        let slot = self.cycles.get_mut(cycle as usize);
        if slot.is_none() {
            self.overflow += 1;
        }
        slot
    }

    /// Record the controller's answer to `cycle`, received at `received_ns`. Only the first
    /// answer counts (a repeated one changes nothing).
    pub fn answer(&mut self, cycle: u64, state_received_ns: u64, sent_ns: u64, received_ns: u64) {
        if let Some(c) = self.cycles.get_mut(cycle as usize) {
            if c.command_received_ns == 0 {
                c.state_received_ns = state_received_ns;
                c.command_sent_ns = sent_ns;
                c.command_received_ns = received_ns;
            }
        }
    }

    /// The recorded cycles (those that started, up to `cycles`).
    pub fn records(&self, cycles: u64) -> &[CycleTiming] {
        &self.cycles[..(cycles as usize).min(self.cycles.len())]
    }

    /// The first `cycles` records as CSV.
    pub fn to_csv(&self, cycles: u64) -> String {
        let records = self.records(cycles);
        let mut out = String::with_capacity(records.len() * 96 + HEADER.len() + 1);
        out.push_str(HEADER);
        out.push('\n');
        for (i, c) in records.iter().enumerate() {
            let _ = writeln!(
                out,
                "{i},{},{},{},{},{},{},{}",
                c.tick_ns,
                c.woke_ns,
                c.state_sent_ns,
                c.state_received_ns,
                c.command_sent_ns,
                c.command_received_ns,
                c.deadline_ns
            );
        }
        out
    }

    /// Write the first `cycles` records to `path`.
    pub fn write(&self, path: &Path, cycles: u64) -> Result<()> {
        std::fs::write(path, self.to_csv(cycles))
            .with_context(|| format!("cannot write the timing log {}", path.display()))
    }
}

/// Parse a timing log written by [`TimingLog::write`].
pub fn parse_csv(text: &str) -> Result<Vec<CycleTiming>> {
    let mut lines = text.lines();
    if lines.next() != Some(HEADER) {
        bail!("not a timing log (unexpected header)");
    }
    let mut out = Vec::new();
    for (n, line) in lines.enumerate() {
        let fields: Vec<u64> = line
            .split(',')
            .map(str::parse)
            .collect::<Result<_, _>>()
            .with_context(|| format!("timing log line {}: `{line}`", n + 2))?;
        let [_, tick, woke, sent, received, answered, back, deadline] = fields[..] else {
            bail!("timing log line {}: expected 8 fields: `{line}`", n + 2);
        };
        out.push(CycleTiming {
            tick_ns: tick,
            woke_ns: woke,
            state_sent_ns: sent,
            state_received_ns: received,
            command_sent_ns: answered,
            command_received_ns: back,
            deadline_ns: deadline,
        });
    }
    Ok(out)
}

/// Read a timing log file.
pub fn read(path: &Path) -> Result<Vec<CycleTiming>> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read the timing log {}", path.display()))?;
    parse_csv(&text).with_context(|| path.display().to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_log_round_trips_through_csv() {
        let mut log = TimingLog::with_capacity(3);
        let c = log.cycle(1).unwrap();
        c.tick_ns = 1_000;
        c.woke_ns = 1_010;
        c.state_sent_ns = 1_020;
        c.deadline_ns = 1_900;
        log.answer(1, 1_050, 1_060, 1_100);
        log.answer(1, 9, 9, 9); // a repeated answer changes nothing
        assert!(log.cycle(3).is_none());
        assert_eq!(log.overflow, 1);
        let parsed = parse_csv(&log.to_csv(2)).unwrap();
        assert_eq!(parsed.len(), 2);
        assert_eq!(parsed[0], CycleTiming::default());
        assert_eq!(parsed[1].command_received_ns, 1_100);
        assert_eq!(parsed[1].state_received_ns, 1_050);
        assert!(parsed[1].on_time());
        assert!(!parsed[0].on_time());
    }

    #[test]
    fn malformed_logs_are_refused() {
        assert!(parse_csv("a,b\n").is_err());
        let bad = format!("{HEADER}\n1,2,3\n");
        assert!(parse_csv(&bad).unwrap_err().to_string().contains("line 2"));
    }
}
