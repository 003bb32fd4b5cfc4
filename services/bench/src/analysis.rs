//! From per-cycle timestamps to the bench's distributions.

use runtime::timing::CycleTiming;
use serde::Serialize;

use crate::stats::Histogram;

/// A wake-up later than this is a stall of the machine (a whole cycle lost).
pub const STALL_NS: u64 = 1_000_000;

/// What one loop's cycles show.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopStats {
    /// Cycles analysed (after the warm-up).
    pub cycles: u64,
    /// Cycles at the start skipped because the answering side was not up yet.
    pub warmup: u64,
    /// Wake-up lateness of the cycle's timer.
    pub lateness: Histogram,
    /// Wake-ups more than [`STALL_NS`] late.
    pub stalls_over_1ms: u64,
    /// Sender → receiver hop (plant → controller): state published to state received.
    pub to_receiver: Histogram,
    /// Receiver's compute: state received to command sent.
    pub compute: Histogram,
    /// Receiver → sender hop (controller → plant): command sent to command received.
    pub to_sender: Histogram,
    /// State published to the command answering it received by the sender ("sense to
    /// command"), whenever it came.
    pub round_trip: Histogram,
    /// Cycles whose answer did not arrive by the deadline (late or never).
    pub deadline_misses: u64,
    /// Of those, cycles never answered at all.
    pub unanswered: u64,
}

/// Analyse the runs of one loop, pooled: each run's warm-up is left out, then every cycle
/// counts alike.
pub fn analyse_runs(runs: &[Vec<CycleTiming>]) -> LoopStats {
    let mut pooled = Vec::with_capacity(runs.iter().map(Vec::len).sum());
    let mut warmup = 0;
    for run in runs {
        let skip = warmup_of(run);
        warmup += skip as u64;
        pooled.extend_from_slice(&run[skip..]);
    }
    LoopStats {
        warmup,
        ..analyse(&pooled)
    }
}

/// Cycles before the first answered one; none for a log without answers.
fn warmup_of(records: &[CycleTiming]) -> usize {
    records
        .iter()
        .position(|c| c.command_received_ns != 0)
        .unwrap_or(0)
}

/// Analyse a loop's records. Cycles before the first answered one are the warm-up (the
/// other process starting) and are left out; a log without any answer (the bare timer loop)
/// has no warm-up and only lateness.
pub fn analyse(records: &[CycleTiming]) -> LoopStats {
    let answered = |c: &CycleTiming| c.command_received_ns != 0;
    let has_answers = records.iter().any(answered);
    let warmup = warmup_of(records);
    let cycles = &records[warmup..];
    let diffs = |f: fn(&CycleTiming) -> Option<(u64, u64)>| -> Histogram {
        Histogram::from_ns(
            cycles
                .iter()
                .filter_map(f)
                .filter(|(from, to)| *from != 0 && *to != 0)
                .map(|(from, to)| to.saturating_sub(from))
                .collect(),
        )
    };
    let lateness: Vec<u64> = cycles
        .iter()
        .filter(|c| c.tick_ns != 0)
        .map(|c| c.woke_ns.saturating_sub(c.tick_ns))
        .collect();
    let stalls = lateness.iter().filter(|l| **l > STALL_NS).count() as u64;
    LoopStats {
        cycles: cycles.len() as u64,
        warmup: warmup as u64,
        lateness: Histogram::from_ns(lateness),
        stalls_over_1ms: stalls,
        to_receiver: diffs(|c| Some((c.state_sent_ns, c.state_received_ns))),
        compute: diffs(|c| Some((c.state_received_ns, c.command_sent_ns))),
        to_sender: diffs(|c| Some((c.command_sent_ns, c.command_received_ns))),
        round_trip: diffs(|c| Some((c.state_sent_ns, c.command_received_ns))),
        deadline_misses: if has_answers {
            cycles.iter().filter(|c| !c.on_time()).count() as u64
        } else {
            0
        },
        unanswered: if has_answers {
            cycles.iter().filter(|c| !answered(c)).count() as u64
        } else {
            0
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cycle(i: u64, late: u64, hop: u64, answered: bool) -> CycleTiming {
        let tick = 1_000_000 * (i + 1);
        let sent = tick + late + 1_000;
        CycleTiming {
            tick_ns: tick,
            woke_ns: tick + late,
            state_sent_ns: sent,
            state_received_ns: if answered { sent + hop } else { 0 },
            command_sent_ns: if answered { sent + hop + 2_000 } else { 0 },
            command_received_ns: if answered { sent + 2 * hop + 2_000 } else { 0 },
            deadline_ns: tick + 900_000,
        }
    }

    #[test]
    fn hops_compute_and_misses_come_from_the_stamps() {
        let mut records = vec![cycle(0, 5_000, 0, false), cycle(1, 5_000, 0, false)];
        records.extend((2..12).map(|i| cycle(i, 10_000, 30_000, true)));
        records.push(cycle(12, 10_000, 600_000, true)); // answered after the deadline
        records.push(cycle(13, 1_500_000, 0, false)); // a stall, never answered
        let s = analyse(&records);
        assert_eq!(s.warmup, 2);
        assert_eq!(s.cycles, 12);
        assert_eq!(s.to_receiver.count, 11);
        assert_eq!(s.to_receiver.p50_us, 30.0);
        assert_eq!(s.compute.p50_us, 2.0);
        assert_eq!(s.round_trip.p50_us, 62.0);
        assert_eq!(s.round_trip.max_us, 1202.0);
        assert_eq!(s.deadline_misses, 2);
        assert_eq!(s.unanswered, 1);
        assert_eq!(s.stalls_over_1ms, 1);
        assert_eq!(s.lateness.max_us, 1500.0);
    }

    #[test]
    fn runs_pool_after_each_warm_up() {
        let run = |late| -> Vec<CycleTiming> {
            let mut records = vec![cycle(0, 5_000, 0, false)];
            records.extend((1..5).map(|i| cycle(i, late, 30_000, true)));
            records
        };
        let s = analyse_runs(&[run(10_000), run(20_000)]);
        assert_eq!((s.warmup, s.cycles), (2, 8));
        assert_eq!(s.deadline_misses, 0);
        assert_eq!(s.lateness.max_us, 20.0);
        assert_eq!(s.round_trip.count, 8);
    }

    #[test]
    fn a_timer_only_log_has_lateness_and_nothing_else() {
        let records: Vec<_> = (0..100).map(|i| cycle(i, 20_000, 0, false)).collect();
        let s = analyse(&records);
        assert_eq!(s.warmup, 0);
        assert_eq!(s.cycles, 100);
        assert_eq!(s.lateness.p50_us, 20.0);
        assert!(s.round_trip.is_empty());
        assert_eq!(s.deadline_misses, 0);
    }
}
