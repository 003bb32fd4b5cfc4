//! Log times: wall-clock UNIX epoch nanoseconds that keep the plant's own spacing.
//!
//! A viewer shows log times as dates, so they must be wall-clock; plots and the 3D view need
//! them spaced as the plant stepped, also in a lockstep run many times faster than real time.
//! So the first state fixes when the plant's time zero was on the wall clock, and every message
//! is logged at that instant plus its plant time. The plant time itself stays in the message
//! (`stamp_ns`).

use std::collections::VecDeque;
use std::time::{SystemTime, UNIX_EPOCH};

/// How many recent states the clock remembers for looking up the stamp of the state a
/// command answers. Commands arrive within a few cycles of their state; this covers seconds.
pub(crate) const REMEMBERED_STATES: usize = 4096;

/// The wall clock now, UNIX epoch ns.
pub(crate) fn unix_now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// Plant time as the recorder knows it: the stamps of recent states by `seq`, and the wall
/// clock's reading at plant time zero.
#[derive(Debug, Default)]
pub(crate) struct PlantClock {
    recent: VecDeque<(u64, u64)>,
    epoch_of_zero: Option<u64>,
}

impl PlantClock {
    /// A state numbered `seq` stamped `stamp_ns`, received when the wall clock read `now_ns`.
    pub(crate) fn observe(&mut self, seq: u64, stamp_ns: u64, now_ns: u64) {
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
        if self.epoch_of_zero.is_none() {
            self.epoch_of_zero = Some(now_ns.saturating_sub(stamp_ns));
        }
    }

    /// The stamp of state `seq` if remembered, else that of the newest state (0 before any).
    pub(crate) fn stamp_of(&self, seq: u64) -> u64 {
        match self.recent.binary_search_by_key(&seq, |&(s, _)| s) {
            Ok(index) => self.recent[index].1,
            Err(_) => self.latest(),
        }
    }

    /// The newest state's stamp (0 before any).
    pub(crate) fn latest(&self) -> u64 {
        self.recent.back().map_or(0, |&(_, stamp)| stamp)
    }

    /// The log time of plant time `stamp_ns`; before the first state, the wall clock `now_ns`.
    pub(crate) fn log_time(&self, stamp_ns: u64, now_ns: u64) -> u64 {
        self.epoch_of_zero
            .map_or(now_ns, |zero| zero.saturating_add(stamp_ns))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_take_the_stamp_of_the_state_they_answer() {
        let mut clock = PlantClock::default();
        for seq in 0..10 {
            clock.observe(seq, 1_000 + seq * 1_000_000, 0);
        }
        assert_eq!(clock.stamp_of(3), 3_001_000);
        // Unknown: the newest state's stamp.
        assert_eq!(clock.stamp_of(99), 9_001_000);
        // A repeated number (the plant's last state) replaces the stamp.
        clock.observe(9, 9_500_000, 0);
        assert_eq!(clock.stamp_of(9), 9_500_000);
        assert_eq!(clock.recent.len(), 10);
        // A restarted plant counts from 0 again.
        clock.observe(0, 5, 0);
        assert_eq!(clock.stamp_of(3), 5);
        assert_eq!(clock.latest(), 5);
    }

    #[test]
    fn the_clock_remembers_a_bounded_number_of_states() {
        let mut clock = PlantClock::default();
        for seq in 0..(REMEMBERED_STATES as u64 * 2) {
            clock.observe(seq, seq, 0);
        }
        assert_eq!(clock.recent.len(), REMEMBERED_STATES);
    }

    #[test]
    fn log_times_are_the_wall_clock_at_plant_zero_plus_plant_time() {
        let mut clock = PlantClock::default();
        let wall = 1_700_000_000_000_000_000;
        // Before any state: the wall clock.
        assert_eq!(clock.log_time(0, wall), wall);
        // The first state arrives 3 ms of plant time in, at `wall`.
        clock.observe(3, 3_000_000, wall);
        assert_eq!(clock.log_time(3_000_000, wall + 999), wall);
        // Later states keep the plant's spacing whatever the wall clock does.
        clock.observe(4, 4_000_000, wall + 50_000_000);
        assert_eq!(clock.log_time(4_000_000, 0), wall + 1_000_000);
    }
}
