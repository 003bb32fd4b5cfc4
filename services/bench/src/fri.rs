//! The FRI loop's figures, from the emulated KRC's log and the remote's, joined by the
//! measurement's sequence number.
//!
//! The KRC's clock runs the loop: each measurement (MSR) must be answered (CMD) before the
//! next one, which is what the KRC's quality judgement sees. The FRI driver answers first and
//! publishes after, so the controller is off that path: its command for the state of
//! measurement k is read when measurement k+1 comes, and is late when it is not there by then.

use runtime::fri_timing::{KrcCycle, RemoteCycle};
use serde::Serialize;

use crate::stats::Histogram;

/// Cycles per quality level the KRC reported.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct QualityCounts {
    /// UNACCEPTABLE.
    pub unacceptable: u64,
    /// BAD.
    pub bad: u64,
    /// OK.
    pub ok: u64,
    /// PERFECT.
    pub perfect: u64,
}

impl QualityCounts {
    fn count(&mut self, quality: u64) {
        match quality {
            0 => self.unacceptable += 1,
            1 => self.bad += 1,
            2 => self.ok += 1,
            _ => self.perfect += 1,
        }
    }

    fn add(&mut self, other: &QualityCounts) {
        self.unacceptable += other.unacceptable;
        self.bad += other.bad;
        self.ok += other.ok;
        self.perfect += other.perfect;
    }

    /// Cycles counted.
    pub fn total(&self) -> u64 {
        self.unacceptable + self.bad + self.ok + self.perfect
    }
}

/// What one FRI loop's cycles show (the stack's or the bare remote's).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FriLoopStats {
    /// KRC cycles analysed: after the warm-up, without the last one (whose answer the
    /// emulator, stopping, never judged).
    pub cycles: u64,
    /// Cycles at the start before the KRC accepted its first answer.
    pub warmup: u64,
    /// The KRC's round trip: MSR handed to the kernel → CMD received by its kernel, over
    /// the answers that came within the cycle.
    pub round_trip: Histogram,
    /// MSR sent → read by the remote.
    pub to_remote: Histogram,
    /// MSR read → CMD sent by the remote (decode, command, encode, send).
    pub remote_answer: Histogram,
    /// CMD sent → received by the KRC's kernel.
    pub to_krc: Histogram,
    /// Cycles the KRC closed without an answer in time.
    pub missed: u64,
    /// Cycles per quality level, from a full statistics window after the warm-up on.
    pub quality: QualityCounts,
    /// Fallbacks to monitor mode during the run.
    pub fallbacks: u64,
    /// Cycles in command mode.
    pub commanding: u64,
    /// (Stack) MSR read → robot state published.
    pub publish: Histogram,
    /// (Stack) state published → read by the controller.
    pub to_controller: Histogram,
    /// (Stack) the controller's compute: state read → command sent.
    pub compute: Histogram,
    /// (Stack) state published → the command answering it sent ("sense → command").
    pub sense_to_command: Histogram,
    /// (Stack) command sent → read by the driver, at the next measurement.
    pub command_wait: Histogram,
    /// (Stack) states whose command was not there when the next measurement was handled.
    pub late_commands: u64,
    /// (Stack) states the late-command count is out of (from the controller's first answer).
    pub commanded_states: u64,
}

/// One run of a loop: the two logs.
#[derive(Debug, Clone, Default)]
pub struct FriRun {
    /// The KRC's log.
    pub krc: Vec<KrcCycle>,
    /// The remote's log.
    pub remote: Vec<RemoteCycle>,
}

/// For each KRC cycle, the remote's record of its measurement, if the remote handled it.
/// Both sequences count up by one per measurement (the remote skips those it fell behind on),
/// wrapping at 2^16.
fn join(krc: &[KrcCycle], remote: &[RemoteCycle]) -> Vec<Option<usize>> {
    let mut of = vec![None; krc.len()];
    let mut k = 0;
    for (i, r) in remote.iter().enumerate() {
        while k < krc.len() && krc[k].seq != r.msr_seq {
            k += 1;
        }
        if k == krc.len() {
            break;
        }
        of[k] = Some(i);
        k += 1;
    }
    of
}

/// Sample collector: pairs of stamps, both non-zero, as their difference.
#[derive(Default)]
struct Samples(Vec<u64>);

impl Samples {
    fn push(&mut self, from: u64, to: u64) {
        if from != 0 && to != 0 {
            self.0.push(to.saturating_sub(from));
        }
    }
    fn histogram(self) -> Histogram {
        Histogram::from_ns(self.0)
    }
}

/// Analyse the runs of one loop, pooled. `quality_window` is the length of the KRC's
/// statistics window: the quality over a window still filling after the warm-up is left out.
pub fn analyse(runs: &[FriRun], quality_window: usize) -> FriLoopStats {
    let mut round_trip = Samples::default();
    let mut to_remote = Samples::default();
    let mut remote_answer = Samples::default();
    let mut to_krc = Samples::default();
    let mut publish = Samples::default();
    let mut to_controller = Samples::default();
    let mut compute = Samples::default();
    let mut sense_to_command = Samples::default();
    let mut command_wait = Samples::default();
    let (mut cycles, mut warmup, mut missed, mut fallbacks, mut commanding) = (0, 0, 0, 0, 0);
    let (mut late_commands, mut commanded_states) = (0, 0);
    let mut quality = QualityCounts::default();
    for run in runs {
        let krc = &run.krc;
        let first = krc
            .iter()
            .position(|c| c.cmd_received_ns != 0)
            .unwrap_or(krc.len());
        // The last cycle's answer was never judged: the emulator stopped first.
        let end = krc.len().saturating_sub(1).max(first);
        warmup += first as u64;
        cycles += (end - first) as u64;
        let remote_of = join(krc, &run.remote);
        let mut run_quality = QualityCounts::default();
        for (k, c) in krc.iter().enumerate().take(end).skip(first) {
            round_trip.push(c.msr_sent_ns, c.cmd_received_ns);
            if c.cmd_received_ns == 0 {
                missed += 1;
            }
            if k >= first + quality_window {
                run_quality.count(c.quality);
            }
            commanding += c.commanding;
            if let Some(r) = remote_of[k].map(|i| &run.remote[i]) {
                to_remote.push(c.msr_sent_ns, r.received_ns);
                remote_answer.push(r.received_ns, r.answered_ns);
                to_krc.push(r.answered_ns, c.cmd_received_ns);
            }
        }
        quality.add(&run_quality);
        fallbacks += krc.last().map_or(0, |c| c.fallbacks);

        // The controller's side, by the remote's own cycles (its states).
        let remote = &run.remote;
        let answered_from = remote.iter().position(|r| r.command_read_ns != 0);
        for (i, r) in remote.iter().enumerate() {
            publish.push(r.received_ns, r.published_ns);
            to_controller.push(r.published_ns, r.state_received_ns);
            compute.push(r.state_received_ns, r.command_sent_ns);
            sense_to_command.push(r.published_ns, r.command_sent_ns);
            command_wait.push(r.command_sent_ns, r.command_read_ns);
            // A state is judged once the next measurement has been handled.
            let Some(next) = remote.get(i + 1) else {
                continue;
            };
            if answered_from.is_some_and(|from| i >= from) {
                commanded_states += 1;
                if r.command_read_ns == 0 || r.command_read_ns > next.read_ns {
                    late_commands += 1;
                }
            }
        }
    }
    FriLoopStats {
        cycles,
        warmup,
        round_trip: round_trip.histogram(),
        to_remote: to_remote.histogram(),
        remote_answer: remote_answer.histogram(),
        to_krc: to_krc.histogram(),
        missed,
        quality,
        fallbacks,
        commanding,
        publish: publish.histogram(),
        to_controller: to_controller.histogram(),
        compute: compute.histogram(),
        sense_to_command: sense_to_command.histogram(),
        command_wait: command_wait.histogram(),
        late_commands,
        commanded_states,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A KRC cycle `k` sent at k ms, answered `rtt` µs later (0: missed).
    fn krc(k: u64, rtt_us: u64, quality: u64) -> KrcCycle {
        let sent = (k + 1) * 1_000_000;
        KrcCycle {
            seq: (k + 1) % 65_536,
            msr_sent_ns: sent,
            cmd_received_ns: if rtt_us > 0 { sent + rtt_us * 1000 } else { 0 },
            quality,
            commanding: 1,
            fallbacks: 0,
        }
    }

    /// The remote's record of KRC cycle `k`, with a controller answering `late` or not.
    fn remote(k: u64, controller: bool) -> RemoteCycle {
        let sent = (k + 1) * 1_000_000;
        RemoteCycle {
            msr_seq: (k + 1) % 65_536,
            received_ns: sent + 10_000,
            answered_ns: sent + 20_000,
            published_ns: sent + 25_000,
            state_received_ns: if controller { sent + 35_000 } else { 0 },
            command_sent_ns: if controller { sent + 37_000 } else { 0 },
            command_read_ns: 0,
            read_ns: sent + 12_000,
        }
    }

    #[test]
    fn hops_misses_quality_and_late_commands_come_from_the_joined_logs() {
        // Cycles 0-1 unanswered (warm-up), 2-9 answered at 30 µs but 6, the last unjudged.
        let krc: Vec<_> = (0..10)
            .map(|k| match k {
                0 | 1 => krc(k, 0, 0),
                6 => krc(k, 0, 2),
                _ => krc(k, 30, 3),
            })
            .collect();
        // The remote missed measurement 6 (fell behind) and its controller answered from
        // state 3 on; the command of state 5 was read one measurement late.
        let mut remote: Vec<_> = (0..10)
            .filter(|k| *k != 6)
            .map(|k| remote(k, k >= 3))
            .collect();
        for i in 0..remote.len() - 1 {
            let next_read = remote[i + 1].read_ns;
            if remote[i].command_sent_ns != 0 {
                remote[i].command_read_ns = if i == 5 { next_read + 1 } else { next_read };
            }
        }
        let run = FriRun { krc, remote };
        let s = analyse(&[run], 2);
        assert_eq!((s.warmup, s.cycles), (2, 7));
        assert_eq!(s.missed, 1);
        assert_eq!(s.round_trip.count, 6);
        assert_eq!(s.round_trip.p50_us, 30.0);
        assert_eq!(s.to_remote.p50_us, 10.0);
        assert_eq!(s.remote_answer.p50_us, 10.0);
        assert_eq!(s.to_krc.p50_us, 10.0);
        assert_eq!(
            s.to_remote.count, 6,
            "measurement 6 never reached the remote"
        );
        // Quality from cycle 2 + 2 on: 4, 5, 7, 8 perfect and 6 ok.
        assert_eq!(
            s.quality,
            QualityCounts {
                perfect: 4,
                ok: 1,
                ..Default::default()
            }
        );
        assert_eq!(s.compute.p50_us, 2.0);
        assert_eq!(s.sense_to_command.p50_us, 12.0);
        // The remote's states 3..=7 are judged (8, the last, has no next measurement); that
        // of index 5 was late.
        assert_eq!((s.commanded_states, s.late_commands), (5, 1));
    }

    #[test]
    fn the_sequence_wraps_and_runs_pool() {
        let krc: Vec<_> = (65_530..65_540).map(|k| krc(k, 40, 3)).collect();
        let remote: Vec<_> = (65_530..65_540).map(|k| remote(k, false)).collect();
        let run = FriRun { krc, remote };
        let s = analyse(&[run.clone(), run], 100);
        assert_eq!(s.cycles, 18);
        assert_eq!(s.to_remote.count, 18, "joined across the wrap");
        assert_eq!(s.quality.total(), 0, "the window never filled");
        assert!(s.compute.is_empty());
        assert_eq!(s.commanded_states, 0);
    }

    #[test]
    fn a_loop_never_answered_is_all_warm_up() {
        let krc: Vec<_> = (0..5).map(|k| krc(k, 0, 0)).collect();
        let s = analyse(
            &[FriRun {
                krc,
                remote: vec![],
            }],
            100,
        );
        assert_eq!((s.warmup, s.cycles, s.missed), (5, 0, 0));
        assert!(s.round_trip.is_empty());
    }
}
