//! The report of `supervisor bench --plant fri`: the FRI loop through the stack against the
//! bare FRI remote on the same emulated KRC, and the controller's late commands against the
//! bare iceoryx2 ping-pong's late answers.

use std::fmt::Write as _;

use serde::Serialize;

use crate::analysis::LoopStats;
use crate::fri::{FriLoopStats, QualityCounts};
use crate::report::{
    fmt_rate, histogram_header, histogram_row, late_commands_target, rate, ratio,
    targets_and_measures, RtInForce, Target,
};
use crate::spread::{spread_lines, RunSpread};

/// How the FRI bench ran.
#[derive(Debug, Clone, Serialize)]
pub struct FriBenchConfig {
    /// KRC cycles per loop, over all runs.
    pub cycles: u64,
    /// Runs, the loops in turn in each.
    pub runs: u64,
    /// The KRC's cycle, ms.
    pub cycle_ms: u32,
    /// Core map, `krc=N,driver=M,controller=K`.
    pub core_map: String,
    /// The KRC's quality thresholds: `lenient` (as `supervisor run` uses) or `strict`.
    pub quality_thresholds: String,
    /// The command line, to repeat the run.
    pub command: String,
}

/// Stack over the bare remote.
#[derive(Debug, Clone, Serialize)]
pub struct FriRatios {
    /// KRC round trip p50, stack / bare remote.
    pub round_trip_p50: Option<f64>,
    /// KRC round trip p99, stack / bare remote.
    pub round_trip_p99: Option<f64>,
    /// Late commands per cycle over the ping-pong's late answers per cycle.
    pub late_vs_ipc: Option<f64>,
}

/// Everything one FRI bench found.
#[derive(Debug, Clone, Serialize)]
pub struct FriBenchReport {
    /// How it ran.
    pub config: FriBenchConfig,
    /// Real-time measures in force, per process.
    pub rt: Vec<RtInForce>,
    /// The stack: KRC emulator, FRI driver, controller.
    pub stack: FriLoopStats,
    /// The bare FRI remote on the same emulator.
    pub bare: FriLoopStats,
    /// The bare iceoryx2 ping-pong (two processes, the stack's ports).
    pub ipc: LoopStats,
    /// Stack over baselines.
    pub ratios: FriRatios,
    /// How the key figures moved from run to run.
    pub spread: Vec<RunSpread>,
    /// The targets.
    pub targets: Vec<Target>,
    /// Cycles in which the driver's gate held still for want of a fresh command (a late
    /// command is covered by the previous one for a few cycles), over all runs.
    pub driver_held: Option<u64>,
    /// Observations a reader needs.
    pub notes: Vec<String>,
}

fn quality_line(q: &QualityCounts) -> String {
    format!(
        "PERFECT {}, OK {}, BAD {}, UNACCEPTABLE {}",
        q.perfect, q.ok, q.bad, q.unacceptable
    )
}

impl FriBenchReport {
    /// Assemble the report, computing the ratios and judging the targets.
    pub fn new(
        config: FriBenchConfig,
        rt: Vec<RtInForce>,
        (stack, bare, ipc): (FriLoopStats, FriLoopStats, LoopStats),
        spread: Vec<RunSpread>,
        notes: Vec<String>,
    ) -> Self {
        let late_rate = rate(stack.late_commands, stack.commanded_states);
        let ratios = FriRatios {
            round_trip_p50: ratio(stack.round_trip.p50_us, bare.round_trip.p50_us),
            round_trip_p99: ratio(stack.round_trip.p99_us, bare.round_trip.p99_us),
            late_vs_ipc: ratio(late_rate, rate(ipc.deadline_misses, ipc.cycles)),
        };
        let fmt_ratio = |r: Option<f64>| r.map_or("n/a".to_string(), |r| format!("{r:.2}x"));
        let below_best = stack.quality.total() - stack.quality.perfect;
        let targets = vec![
            Target {
                name: "FRI round trip p50 vs bare FRI remote".into(),
                value: format!(
                    "{} ({:.1} vs {:.1} µs)",
                    fmt_ratio(ratios.round_trip_p50),
                    stack.round_trip.p50_us,
                    bare.round_trip.p50_us
                ),
                limit: "<= 1.2x".into(),
                met: ratios.round_trip_p50.map(|r| r <= 1.2),
            },
            Target {
                name: "FRI round trip p99".into(),
                value: format!("{:.1} µs", stack.round_trip.p99_us),
                limit: "<= 300 µs".into(),
                met: (!stack.round_trip.is_empty()).then_some(stack.round_trip.p99_us <= 300.0),
            },
            Target {
                name: "link at its best quality, no fallback".into(),
                value: format!(
                    "{below_best} of {} cycles below PERFECT, {} fallbacks",
                    stack.quality.total(),
                    stack.fallbacks
                ),
                limit: "0 and 0".into(),
                met: (stack.quality.total() > 0).then_some(below_best == 0 && stack.fallbacks == 0),
            },
            late_commands_target(late_rate, stack.commanded_states, &ipc),
        ];
        Self {
            config,
            rt,
            stack,
            bare,
            ipc,
            ratios,
            spread,
            targets,
            driver_held: None,
            notes,
        }
    }

    /// The report as a text table.
    pub fn table(&self) -> String {
        let mut out = String::new();
        let c = &self.config;
        let _ = writeln!(
            out,
            "bench --plant fri: {} KRC cycles per loop at {} ms in {} interleaved runs, cores {}, \
             {} quality thresholds",
            c.cycles, c.cycle_ms, c.runs, c.core_map, c.quality_thresholds
        );
        let _ = writeln!(out, "command: {}", c.command);
        let _ = writeln!(out);
        histogram_header(&mut out);
        let mut row = |name: &str, h| histogram_row(&mut out, name, h);
        let s = &self.stack;
        row(
            "stack: KRC round trip (MSR sent → CMD received)",
            &s.round_trip,
        );
        row("stack: KRC → driver (MSR sent → read)", &s.to_remote);
        row(
            "stack: driver answer (MSR read → CMD sent)",
            &s.remote_answer,
        );
        row("stack: driver → KRC (CMD sent → received)", &s.to_krc);
        row("stack: driver publish (MSR read → state sent)", &s.publish);
        row("stack: driver → controller hop", &s.to_controller);
        row("stack: controller compute", &s.compute);
        row(
            "stack: sense → command (state → command sent)",
            &s.sense_to_command,
        );
        row("stack: command waits for the next MSR", &s.command_wait);
        let b = &self.bare;
        row("bare FRI remote: KRC round trip", &b.round_trip);
        row("bare FRI remote: KRC → remote", &b.to_remote);
        row("bare FRI remote: remote answer", &b.remote_answer);
        row("bare FRI remote: remote → KRC", &b.to_krc);
        row("iceoryx2 ping-pong: round trip", &self.ipc.round_trip);
        let _ = writeln!(out);
        for (name, l) in [("stack", s), ("bare remote", b)] {
            let _ = writeln!(
                out,
                "KRC, {name}: {} cycles ({} warm-up cycles left out), {} missed, {} in command \
                 mode, {} fallbacks; quality from a full window on: {}",
                l.cycles,
                l.warmup,
                l.missed,
                l.commanding,
                l.fallbacks,
                quality_line(&l.quality)
            );
        }
        let _ = writeln!(
            out,
            "late commands: {} of {} states ({} per 10k) not read by the next measurement; \
             ping-pong late answers {} of {} ({} per 10k)",
            s.late_commands,
            s.commanded_states,
            fmt_rate(rate(s.late_commands, s.commanded_states)),
            self.ipc.deadline_misses,
            self.ipc.cycles,
            fmt_rate(rate(self.ipc.deadline_misses, self.ipc.cycles))
        );
        if let Some(held) = self.driver_held {
            let _ = writeln!(
                out,
                "the stack's driver held still for want of a fresh command in {held} cycles"
            );
        }
        let r = &self.ratios;
        let f = |x: Option<f64>| x.map_or("n/a".to_string(), |x| format!("{x:.2}"));
        let _ = writeln!(
            out,
            "ratios: KRC round trip stack/bare remote p50 {} p99 {}; late commands vs ping-pong's \
             late answers {}",
            f(r.round_trip_p50),
            f(r.round_trip_p99),
            f(r.late_vs_ipc)
        );
        if !self.spread.is_empty() {
            let _ = writeln!(out);
            spread_lines(&mut out, c.runs, &self.spread);
        }
        targets_and_measures(&mut out, &self.targets, &self.rt);
        for note in &self.notes {
            let _ = writeln!(out, "note: {note}");
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fri::{analyse, FriRun};
    use runtime::fri_timing::{KrcCycle, RemoteCycle};

    fn run(rtt_us: u64) -> FriRun {
        let krc = (0..300u64)
            .map(|k| KrcCycle {
                seq: k + 1,
                msr_sent_ns: (k + 1) * 1_000_000,
                cmd_received_ns: (k + 1) * 1_000_000 + rtt_us * 1000,
                quality: 3,
                commanding: 0,
                fallbacks: 0,
            })
            .collect();
        let remote = (0..300u64)
            .map(|k| RemoteCycle {
                msr_seq: k + 1,
                received_ns: (k + 1) * 1_000_000 + 5_000,
                answered_ns: (k + 1) * 1_000_000 + 10_000,
                ..Default::default()
            })
            .collect();
        FriRun { krc, remote }
    }

    #[test]
    fn ratios_targets_and_the_table_follow_the_numbers() {
        let stack = analyse(&[run(60)], 100);
        let bare = analyse(&[run(40)], 100);
        let report = FriBenchReport::new(
            FriBenchConfig {
                cycles: 300,
                runs: 1,
                cycle_ms: 1,
                core_map: "krc=0,driver=0,controller=1".into(),
                quality_thresholds: "lenient".into(),
                command: "supervisor bench --plant fri".into(),
            },
            vec![],
            (stack, bare, crate::analysis::analyse(&[])),
            vec![RunSpread::new("stack KRC round trip p50 (µs)", vec![60.0])],
            vec!["a note".into()],
        );
        assert!((report.ratios.round_trip_p50.unwrap() - 1.5).abs() < 1e-9);
        let met: Vec<_> = report.targets.iter().map(|t| t.met).collect();
        // 1.5x over the bare remote; p99 60 µs; all PERFECT; no ping-pong measured.
        assert_eq!(met, vec![Some(false), Some(true), Some(true), None]);
        let table = report.table();
        for needle in [
            "stack: KRC round trip",
            "bare FRI remote: KRC round trip",
            "quality from a full window on: PERFECT 199",
            "late commands",
            "spread over 1 runs",
            "a note",
        ] {
            assert!(table.contains(needle), "{needle}:\n{table}");
        }
    }
}
