//! The bench report: the distributions of the stack and of its baselines, the ratios between
//! them, and the targets, as a table and as JSON.

use std::fmt::Write as _;

use serde::Serialize;

use crate::analysis::LoopStats;
use crate::spread::{spread_lines, RunSpread};
use crate::stats::{Histogram, THRESHOLDS_US};

/// How the bench ran.
#[derive(Debug, Clone, Serialize)]
pub struct BenchConfig {
    /// Cycles asked for, per loop (over all runs).
    pub cycles: u64,
    /// Runs: each loop runs `cycles / runs` cycles per run, the loops in turn.
    pub runs: u64,
    /// Wait strategy of every process.
    pub wait: String,
    /// `spin-event` window, µs.
    pub spin_us: u64,
    /// `poll` offset of the controller after the tick, µs.
    pub poll_offset_us: u64,
    /// Command deadline after the tick, µs.
    pub deadline_us: u64,
    /// Core map, `plant=N,controller=M`.
    pub core_map: String,
    /// Background load processes.
    pub load: usize,
    /// CPUs the bench may use.
    pub cpus: Vec<usize>,
    /// The command line, to repeat the run.
    pub command: String,
}

/// Which real-time measures one process had in force.
#[derive(Debug, Clone, Serialize)]
pub struct RtInForce {
    /// The process.
    pub process: String,
    /// Its report, e.g. `cpu 0: on, mlockall: on, SCHED_FIFO 80: on, ...`.
    pub measures: String,
}

/// The lockstep simulation of the default task, re-measured.
#[derive(Debug, Clone, Serialize)]
pub struct LockstepSpeed {
    /// Simulated time, s.
    pub simulated_s: f64,
    /// Wall time, s.
    pub wall_s: f64,
    /// Simulated over wall time.
    pub speed_ratio: f64,
    /// Whether the task succeeded.
    pub success: bool,
    /// Wall time of one lockstep cycle of the stack (plant, controller and supervisor
    /// exchanging their messages through iceoryx2), µs.
    pub cycle_us: f64,
    /// Wall time of one cycle of the same run's TCP path replayed through the scene's world
    /// in-process (a sense and a physics step, nothing else), µs.
    pub bare_step_us: f64,
    /// `cycle_us / bare_step_us`: what the processes and their IPC cost lockstep on top of
    /// the physics (1 would be free).
    pub ipc_cost_ratio: Option<f64>,
}

/// Stack over baseline (None where the baseline is zero or missing).
#[derive(Debug, Clone, Serialize)]
pub struct Ratios {
    /// Plant wake-up lateness p50, stack / bare timer loop.
    pub lateness_p50: Option<f64>,
    /// Plant wake-up lateness p99, stack / bare timer loop.
    pub lateness_p99: Option<f64>,
    /// Sense → command p50, stack / iceoryx2 ping-pong round trip (two bare hops).
    pub round_trip_p50_vs_ipc: Option<f64>,
    /// Sense → command p99, stack / iceoryx2 ping-pong round trip.
    pub round_trip_p99_vs_ipc: Option<f64>,
    /// Sense → command p50, stack / the same loop over UDP.
    pub round_trip_p50_vs_udp: Option<f64>,
    /// Sense → command p99, stack / the same loop over UDP.
    pub round_trip_p99_vs_udp: Option<f64>,
    /// Late commands per cycle over the bare timer loop's > 1 ms stalls per cycle.
    pub misses_vs_stalls: Option<f64>,
    /// Late commands per cycle over the ping-pong's late answers per cycle (the same
    /// two-process shape without the stack).
    pub misses_vs_ipc: Option<f64>,
}

/// One target of the issue and whether this run reached it.
#[derive(Debug, Clone, Serialize)]
pub struct Target {
    /// What is compared.
    pub name: String,
    /// The measured value, as text with its unit.
    pub value: String,
    /// The limit.
    pub limit: String,
    /// Reached? (None: not measured in this run.)
    pub met: Option<bool>,
}

/// Everything one bench run found.
#[derive(Debug, Clone, Serialize)]
pub struct BenchReport {
    /// How it ran.
    pub config: BenchConfig,
    /// Real-time measures in force, per process.
    pub rt: Vec<RtInForce>,
    /// The stack: plant → controller → plant.
    pub stack: LoopStats,
    /// The bare timer loop.
    pub timer: LoopStats,
    /// The bare two-process iceoryx2 ping-pong.
    pub ipc: LoopStats,
    /// The same loop over UDP on loopback.
    pub udp: LoopStats,
    /// The lockstep simulation's speed.
    pub lockstep: Option<LockstepSpeed>,
    /// Stack over baselines.
    pub ratios: Ratios,
    /// The targets.
    pub targets: Vec<Target>,
    /// Cycles in which the stack's plant held still for want of a fresh command (its gate's
    /// count: a late command is covered by the previous one for a few cycles).
    pub plant_held: Option<u64>,
    /// How the key figures moved from run to run.
    pub spread: Vec<RunSpread>,
    /// With a service beside the loop: the stack with it against the stack alone, in
    /// alternate runs (the `stack` figures above are those with it).
    pub beside: Option<crate::beside::Beside>,
    /// Observations a reader needs (e.g. a failed task during the stack run).
    pub notes: Vec<String>,
}

/// The header of a table of histograms.
pub(crate) fn histogram_header(out: &mut String) {
    let _ = writeln!(
        out,
        "{:<48} {:>7} {:>8} {:>8} {:>8} {:>8} {:>8} {:>6} {:>6} {:>6} {:>6}",
        "latency (µs)",
        "count",
        "p50",
        "p90",
        "p99",
        "p99.9",
        "max",
        format!(">{}", THRESHOLDS_US[0]),
        format!(">{}", THRESHOLDS_US[1]),
        format!(">{}", THRESHOLDS_US[2]),
        format!(">{}", THRESHOLDS_US[3]),
    );
}

/// One histogram as a row of that table.
pub(crate) fn histogram_row(out: &mut String, name: &str, h: &Histogram) {
    let _ = writeln!(
        out,
        "{:<48} {:>7} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>8.1} {:>6} {:>6} {:>6} {:>6}",
        name,
        h.count,
        h.p50_us,
        h.p90_us,
        h.p99_us,
        h.p999_us,
        h.max_us,
        h.over_us[0],
        h.over_us[1],
        h.over_us[2],
        h.over_us[3]
    );
}

/// The targets and the real-time measures, as the end of a report's table.
pub(crate) fn targets_and_measures(out: &mut String, targets: &[Target], rt: &[RtInForce]) {
    let _ = writeln!(out);
    let _ = writeln!(out, "targets:");
    for t in targets {
        let verdict = match t.met {
            Some(true) => "met",
            Some(false) => "NOT met",
            None => "not measured",
        };
        let _ = writeln!(
            out,
            "  {:<46} {:<40} {:<10} {verdict}",
            t.name, t.value, t.limit
        );
    }
    let _ = writeln!(out);
    let _ = writeln!(out, "real-time measures in force:");
    for p in rt {
        let _ = writeln!(out, "  {:<26} {}", p.process, p.measures);
    }
}

/// Late commands against the bare iceoryx2 ping-pong's late answers: the same two-process
/// shape without the stack, so a host stall of either CPU costs both alike.
pub(crate) fn late_commands_target(miss_rate: f64, cycles: u64, ipc: &LoopStats) -> Target {
    let ipc_rate = rate(ipc.deadline_misses, ipc.cycles);
    Target {
        name: "late commands vs ping-pong's late answers".into(),
        value: format!(
            "{} per 10k cycles vs {} per 10k",
            fmt_rate(miss_rate),
            fmt_rate(ipc_rate)
        ),
        limit: "<= 1.5x".into(),
        met: (cycles > 0 && ipc.cycles > 0).then_some(miss_rate <= 1.5 * ipc_rate),
    }
}

pub(crate) fn ratio(a: f64, b: f64) -> Option<f64> {
    (b > 0.0 && a.is_finite()).then(|| a / b)
}

pub(crate) fn rate(count: u64, cycles: u64) -> f64 {
    if cycles == 0 {
        0.0
    } else {
        count as f64 / cycles as f64
    }
}

/// The four loops of one bench run.
#[derive(Debug, Clone)]
pub struct Loops {
    /// The stack.
    pub stack: LoopStats,
    /// The bare timer loop.
    pub timer: LoopStats,
    /// The iceoryx2 ping-pong.
    pub ipc: LoopStats,
    /// The loop over UDP.
    pub udp: LoopStats,
}

impl BenchReport {
    /// Assemble the report, computing the ratios and judging the targets.
    pub fn new(
        config: BenchConfig,
        rt: Vec<RtInForce>,
        loops: Loops,
        lockstep: Option<LockstepSpeed>,
        notes: Vec<String>,
    ) -> Self {
        let Loops {
            stack,
            timer,
            ipc,
            udp,
        } = loops;
        let miss_rate = rate(stack.deadline_misses, stack.cycles);
        let stall_rate = rate(timer.stalls_over_1ms, timer.cycles);
        let ratios = Ratios {
            lateness_p50: ratio(stack.lateness.p50_us, timer.lateness.p50_us),
            lateness_p99: ratio(stack.lateness.p99_us, timer.lateness.p99_us),
            round_trip_p50_vs_ipc: ratio(stack.round_trip.p50_us, ipc.round_trip.p50_us),
            round_trip_p99_vs_ipc: ratio(stack.round_trip.p99_us, ipc.round_trip.p99_us),
            round_trip_p50_vs_udp: ratio(stack.round_trip.p50_us, udp.round_trip.p50_us),
            round_trip_p99_vs_udp: ratio(stack.round_trip.p99_us, udp.round_trip.p99_us),
            misses_vs_stalls: ratio(miss_rate, stall_rate),
            misses_vs_ipc: ratio(miss_rate, rate(ipc.deadline_misses, ipc.cycles)),
        };
        let within = |r: Option<f64>, limit: f64| r.map(|r| r <= limit);
        let mut targets = vec![
            Target {
                name: "plant lateness p50 vs bare timer loop".into(),
                value: format!(
                    "{} ({:.1} vs {:.1} µs)",
                    fmt_ratio(ratios.lateness_p50),
                    stack.lateness.p50_us,
                    timer.lateness.p50_us
                ),
                limit: "<= 1.2x".into(),
                met: within(ratios.lateness_p50, 1.2),
            },
            Target {
                name: "plant lateness p99 vs bare timer loop".into(),
                value: format!(
                    "{} ({:.1} vs {:.1} µs)",
                    fmt_ratio(ratios.lateness_p99),
                    stack.lateness.p99_us,
                    timer.lateness.p99_us
                ),
                limit: "<= 1.2x".into(),
                met: within(ratios.lateness_p99, 1.2),
            },
            Target {
                name: "sense→command p50 vs two bare iceoryx2 hops".into(),
                value: format!(
                    "{} ({:.1} vs {:.1} µs)",
                    fmt_ratio(ratios.round_trip_p50_vs_ipc),
                    stack.round_trip.p50_us,
                    ipc.round_trip.p50_us
                ),
                limit: "<= 1.2x".into(),
                met: within(ratios.round_trip_p50_vs_ipc, 1.2),
            },
            Target {
                name: "sense→command p99".into(),
                value: format!("{:.1} µs", stack.round_trip.p99_us),
                limit: "<= 300 µs".into(),
                met: (!stack.round_trip.is_empty()).then_some(stack.round_trip.p99_us <= 300.0),
            },
            late_commands_target(miss_rate, stack.cycles, &ipc),
        ];
        targets.push(match &lockstep {
            Some(l) => Target {
                name: "lockstep default task vs real time".into(),
                value: format!(
                    "{:.1}x ({:.2} s simulated in {:.3} s; cycle {:.1} µs, physics alone {:.1} µs: {})",
                    l.speed_ratio,
                    l.simulated_s,
                    l.wall_s,
                    l.cycle_us,
                    l.bare_step_us,
                    fmt_ratio(l.ipc_cost_ratio)
                ),
                limit: ">= 20x".into(),
                met: Some(l.success && l.speed_ratio >= 20.0),
            },
            None => Target {
                name: "lockstep default task vs real time".into(),
                value: "not measured".into(),
                limit: ">= 20x".into(),
                met: None,
            },
        });
        Self {
            config,
            rt,
            stack,
            timer,
            ipc,
            udp,
            lockstep,
            ratios,
            targets,
            plant_held: None,
            spread: Vec::new(),
            beside: None,
            notes,
        }
    }

    /// Add the comparison with a service beside the loop, and its target: the loop's
    /// figures with the service stay within the noise of the runs without it.
    pub fn set_beside(&mut self, beside: crate::beside::Beside) {
        self.targets.push(Target {
            name: "sense→command p50 with the service vs alone".into(),
            value: format!(
                "{} ({:.1} vs {:.1} µs)",
                fmt_ratio(beside.p50_ratio),
                beside.with.round_trip.p50_us,
                beside.alone.round_trip.p50_us
            ),
            limit: "within noise".into(),
            met: beside.within_noise,
        });
        self.beside = Some(beside);
    }

    /// The report as a text table.
    pub fn table(&self) -> String {
        let mut out = String::new();
        let c = &self.config;
        let _ = writeln!(
            out,
            "bench: {} cycles per loop at 1 kHz in {} interleaved runs, wait {} (spin window {} µs, \
             poll offset {} µs), command deadline {} µs, cores {}, background load {}",
            c.cycles,
            c.runs,
            c.wait,
            c.spin_us,
            c.poll_offset_us,
            c.deadline_us,
            c.core_map,
            c.load
        );
        let _ = writeln!(out, "command: {}", c.command);
        let _ = writeln!(out);
        histogram_header(&mut out);
        let mut row = |name: &str, h: &Histogram| histogram_row(&mut out, name, h);
        let s = &self.stack;
        row("stack: plant loop wake-up lateness", &s.lateness);
        row("stack: plant → controller hop", &s.to_receiver);
        row("stack: controller compute", &s.compute);
        row("stack: controller → plant hop", &s.to_sender);
        row("stack: sense → command", &s.round_trip);
        row(
            "(a) bare timer loop: wake-up lateness",
            &self.timer.lateness,
        );
        for (name, l) in [
            ("(b) iceoryx2 ping-pong", &self.ipc),
            ("(c) stack loop over UDP", &self.udp),
        ] {
            row(&format!("{name}: wake-up lateness"), &l.lateness);
            row(&format!("{name}: hop there"), &l.to_receiver);
            row(&format!("{name}: hop back"), &l.to_sender);
            row(&format!("{name}: round trip"), &l.round_trip);
        }
        let _ = writeln!(out);
        let _ = writeln!(
            out,
            "deadline misses: stack {} of {} cycles ({} never answered, {} warm-up cycles left out); \
             ping-pong {} of {}; UDP {} of {}",
            s.deadline_misses,
            s.cycles,
            s.unanswered,
            s.warmup,
            self.ipc.deadline_misses,
            self.ipc.cycles,
            self.udp.deadline_misses,
            self.udp.cycles
        );
        if let Some(held) = self.plant_held {
            let _ = writeln!(
                out,
                "the stack's plant held still for want of a fresh command in {held} cycles"
            );
        }
        let _ = writeln!(
            out,
            "wake-ups over 1 ms late: stack {}, bare timer loop {} of {} cycles",
            s.stalls_over_1ms, self.timer.stalls_over_1ms, self.timer.cycles
        );
        let r = &self.ratios;
        let f = |x: Option<f64>| x.map_or("n/a".to_string(), |x| format!("{x:.2}"));
        let _ = writeln!(
            out,
            "ratios stack/baseline: lateness p50 {} p99 {}; sense→command vs ping-pong p50 {} p99 {}, \
             vs UDP p50 {} p99 {}; late commands vs stalls {}, vs ping-pong's late answers {}",
            f(r.lateness_p50),
            f(r.lateness_p99),
            f(r.round_trip_p50_vs_ipc),
            f(r.round_trip_p99_vs_ipc),
            f(r.round_trip_p50_vs_udp),
            f(r.round_trip_p99_vs_udp),
            f(r.misses_vs_stalls),
            f(r.misses_vs_ipc)
        );
        if !self.spread.is_empty() {
            let _ = writeln!(out);
            spread_lines(&mut out, c.runs, &self.spread);
        }
        if let Some(beside) = &self.beside {
            let _ = writeln!(out);
            out.push_str(&beside.lines());
        }
        targets_and_measures(&mut out, &self.targets, &self.rt);
        for note in &self.notes {
            let _ = writeln!(out, "note: {note}");
        }
        out
    }
}

/// A ratio as `1.23x`, or `n/a`.
pub(crate) fn fmt_ratio(ratio: Option<f64>) -> String {
    ratio.map_or("n/a".to_string(), |r| format!("{r:.2}x"))
}

pub(crate) fn fmt_rate(rate: f64) -> String {
    format!("{:.1}", rate * 10_000.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::analyse;
    use runtime::timing::CycleTiming;

    fn loop_with(late_ns: u64, hop_ns: u64, cycles: u64, answered: bool) -> LoopStats {
        let records: Vec<_> = (0..cycles)
            .map(|i| {
                let tick = (i + 1) * 1_000_000;
                let sent = tick + late_ns;
                CycleTiming {
                    tick_ns: tick,
                    woke_ns: tick + late_ns,
                    state_sent_ns: sent,
                    state_received_ns: if answered { sent + hop_ns } else { 0 },
                    command_sent_ns: if answered { sent + hop_ns } else { 0 },
                    command_received_ns: if answered { sent + 2 * hop_ns } else { 0 },
                    deadline_ns: tick + 900_000,
                }
            })
            .collect();
        analyse(&records)
    }

    fn config() -> BenchConfig {
        BenchConfig {
            cycles: 100,
            runs: 1,
            wait: "event".into(),
            spin_us: 150,
            poll_offset_us: 250,
            deadline_us: 900,
            core_map: "plant=0,controller=1".into(),
            load: 0,
            cpus: vec![0, 1],
            command: "supervisor bench".into(),
        }
    }

    #[test]
    fn ratios_and_targets_follow_the_numbers() {
        let report = BenchReport::new(
            config(),
            vec![],
            Loops {
                stack: loop_with(11_000, 40_000, 100, true),
                timer: loop_with(10_000, 0, 100, false),
                ipc: loop_with(10_000, 30_000, 100, true),
                udp: loop_with(10_000, 35_000, 100, true),
            },
            Some(LockstepSpeed {
                simulated_s: 20.0,
                wall_s: 0.5,
                speed_ratio: 40.0,
                success: true,
                cycle_us: 25.0,
                bare_step_us: 20.0,
                ipc_cost_ratio: Some(1.25),
            }),
            vec!["a note".into()],
        );
        let r = &report.ratios;
        assert!((r.lateness_p50.unwrap() - 1.1).abs() < 1e-9);
        assert!((r.round_trip_p50_vs_ipc.unwrap() - 80.0 / 60.0).abs() < 1e-9);
        assert_eq!(r.misses_vs_stalls, None, "no stalls, no ratio");
        let met: Vec<_> = report.targets.iter().map(|t| t.met).collect();
        assert_eq!(
            met,
            vec![
                Some(true),
                Some(true),
                Some(false),
                Some(true),
                Some(true),
                Some(true)
            ]
        );
        let table = report.table();
        for needle in [
            "sense → command",
            "bare timer loop",
            "ping-pong",
            "UDP",
            "NOT met",
            "a note",
        ] {
            assert!(table.contains(needle), "{needle}:\n{table}");
        }
        let json = serde_json::to_value(&report).unwrap();
        assert_eq!(json["stack"]["round_trip"]["p50_us"], 80.0);
        assert_eq!(json["targets"].as_array().unwrap().len(), 6);
    }
}
