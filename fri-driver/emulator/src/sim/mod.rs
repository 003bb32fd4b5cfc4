//! The `krc-sim` process: the KRC emulator on loopback UDP (or a test network), for running
//! a remote (the FRI driver) without a robot.
//!
//! With `--task` the emulated arm works in the simulated plant's physics world: every cycle
//! the world's TCP is moved to the arm's pose, and the simulated contact wrench is what the
//! emulated KRC estimates. With `--instance` as well it publishes the objects' ground truth,
//! so that a supervisor can judge the goal, as with the simulated plant.
//!
//! It logs (to stderr) mode changes, fallbacks and the link statistics once per second, and
//! at the end the percentiles of the answer latency over the whole run. Standard output stays
//! free for a launcher's own output.

pub mod latency;
pub mod world;

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{bail, Context, Result};
use fri_driver::codec::InterfaceState;
use fri_driver::lwr::JointVector;
use fri_driver::mounting::{parse_numbers, MountingArgs};
use fri_driver::protocol::{quality_name, Strategy, DEFAULT_REMOTE_PORT};
use runtime::clock::now_ns;
use runtime::fri_timing::{KrcCycle, Log};
use runtime::ipc::{Outbox, TopicKind};
use runtime::{signals, ClockMode};
use shared_types::schema::load_task_file;
use shared_types::{ObjectPoses, Topics};

use crate::udp::{LoopbackRunner, UdpConfig};
use crate::{
    Corruption, FaultConfig, KrcConfig, KrcEmulator, MsrDatagram, PowerCut, QualityLevel,
    QualityThresholds, Schedule, TcpWrenchFrame, MAX_WRENCH,
};

use latency::LatencyHistogram;
use world::{start_joints, WorldCoupling};

/// Seven comma-separated joint positions, rad.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Joints(pub [f64; 7]);

impl std::str::FromStr for Joints {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_numbers::<7>(s).map(Joints)
    }
}

impl std::fmt::Display for Joints {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let parts: Vec<String> = self.0.iter().map(f64::to_string).collect();
        f.write_str(&parts.join(","))
    }
}

/// The frame of the reported `estExtTcpFT`, on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum WrenchFrameArg {
    /// Flange coordinates.
    Flange,
    /// Robot base coordinates.
    Base,
}

/// Command line of the emulator process.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "krc-sim",
    version,
    about = "Emulated KUKA KRC speaking FRI 1.x on loopback UDP or a test network"
)]
pub struct KrcSimArgs {
    /// UDP port of the remote (where measurements are sent).
    #[arg(long, default_value_t = DEFAULT_REMOTE_PORT)]
    pub port: u16,
    /// IP address of the remote: loopback, or the test network 198.18.0.0/15 that tests
    /// build in network namespaces.
    #[arg(long, default_value_t = IpAddr::V4(Ipv4Addr::LOCALHOST))]
    pub remote: IpAddr,
    /// Local IP address to send from (loopback or the test network, as `--remote`).
    #[arg(long, default_value_t = IpAddr::V4(Ipv4Addr::LOCALHOST))]
    pub local_ip: IpAddr,
    /// Local UDP port to send from; 0 picks a free one.
    #[arg(long, default_value_t = 0)]
    pub local_port: u16,
    /// FRI cycle time, ms (1..=100).
    #[arg(long, default_value_t = 1)]
    pub cycle_ms: u32,
    /// Stop after this many cycles; without it, run until interrupted.
    #[arg(long)]
    pub cycles: Option<u64>,
    /// Initial control strategy: 10 joint position, 20 Cartesian impedance.
    #[arg(long, default_value_t = 10, value_parser = parse_strategy)]
    pub strategy: i32,
    /// Consecutive cycles at quality OK or better before a start is granted.
    #[arg(long)]
    pub good_cycles: Option<u32>,
    /// Quality thresholds a loaded, shared machine meets (answer rate 0.25, latency and jitter
    /// up to a cycle, 40 answers in a row may be missed), instead of the strict defaults.
    #[arg(long)]
    pub lenient_quality: bool,
    /// Switch the drives off at this cycle, the interface keeping its state, as an
    /// enabling switch let go in command mode (with --drives-off-for).
    #[arg(long, requires = "drives_off_for")]
    pub drives_off_at: Option<u64>,
    /// How many cycles the drives stay off before the power returns.
    #[arg(long, requires = "drives_off_at")]
    pub drives_off_for: Option<u64>,
    /// Drop a burst of answers starting at this cycle (with --drop-count).
    #[arg(long, requires = "drop_count")]
    pub drop_start: Option<u64>,
    /// Length of the dropped burst, cycles.
    #[arg(long, requires = "drop_start")]
    pub drop_count: Option<u64>,
    /// Drop each answer with this probability instead.
    #[arg(long, conflicts_with = "drop_start")]
    pub drop_prob: Option<f64>,
    /// Damage each outgoing measurement (wrong datagramId) with this probability.
    #[arg(long)]
    pub corrupt_prob: Option<f64>,
    /// Latency added to every answer, ms.
    #[arg(long, default_value_t = 0.0)]
    pub latency_ms: f64,
    /// Extra random latency per answer, uniform in [0, this), ms.
    #[arg(long, default_value_t = 0.0)]
    pub jitter_ms: f64,
    /// Seed of the random faults.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Frame of the reported external TCP wrench.
    #[arg(long, value_enum, default_value_t = WrenchFrameArg::Flange)]
    pub wrench_frame: WrenchFrameArg,
    /// A task file: run the arm in its scene's physics world, starting at the scene's
    /// end-effector start pose.
    #[arg(long)]
    pub task: Option<PathBuf>,
    /// Instance name: publish the objects' ground truth under `pushstack/<instance>/`
    /// (with --task).
    #[arg(long, requires = "task")]
    pub instance: Option<String>,
    /// Base and tool placement (must match the driver's).
    #[command(flatten)]
    pub mounting: MountingArgs,
    /// Joint positions the start pose is solved from (elbow up, flange down), rad; without
    /// --task, the power-on joint positions.
    #[arg(long, default_value_t = Joints(KrcConfig::default().initial_joints), allow_hyphen_values = true)]
    pub seed_joints: Joints,
    /// Sleep between polls of the socket for answers, µs: the resolution of the measured
    /// latency (a shorter sleep measures finer and costs more CPU).
    #[arg(long, default_value_t = 100)]
    pub poll_us: u64,
    /// SCHED_FIFO priority (0: stay SCHED_OTHER). Give the emulated KRC a higher priority
    /// than the driver it tests: the real KRC does not share the remote PC's CPUs.
    #[arg(long, default_value_t = 0)]
    pub rt_priority: i32,
    /// Pin the process to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// Accepted for the launcher's common arguments: the emulated KRC always runs on the wall
    /// clock (`lockstep` is refused).
    #[arg(long, default_value = "realtime")]
    pub clock: ClockMode,
    /// Stop when this process (the launcher) is gone.
    #[arg(long)]
    pub parent_pid: Option<i32>,
    /// Write every cycle's timestamps here at the end (with --cycles, which sizes the log
    /// kept in memory): when each measurement left, when its answer arrived, the quality.
    #[arg(long, requires = "cycles")]
    pub timing: Option<PathBuf>,
}

fn parse_strategy(s: &str) -> Result<i32, String> {
    let n: i32 = s.parse().map_err(|e| format!("{e}"))?;
    Strategy::from_krl_number(n)
        .map(|_| n)
        .ok_or_else(|| format!("strategy {n} is not emulated (10 or 20)"))
}

/// Thresholds for a loaded, shared machine: this checks the plumbing, not the timing. A shared
/// VM freezes a vCPU for tens of milliseconds now and then (up to 63 ms seen by
/// `supervisor bench`), so up to 40 answers in a row may go missing before the link falls back;
/// without real-time scheduling a loaded machine loses up to half the answers of a window.
pub fn lenient_quality() -> QualityThresholds {
    let level = QualityLevel {
        min_answer_rate: 0.25,
        max_latency_cycles: 1.0,
        max_jitter_cycles: 1.0,
        max_consecutive_misses: 40,
    };
    QualityThresholds {
        perfect: level,
        ok: level,
        bad: level,
    }
}

impl KrcSimArgs {
    /// The command line these arguments are parsed from.
    pub fn to_args(&self) -> Vec<String> {
        runtime::service::CommandLine::default()
            .value("port", self.port)
            .value("remote", self.remote)
            .value("local-ip", self.local_ip)
            .value("local-port", self.local_port)
            .value("cycle-ms", self.cycle_ms)
            .option("cycles", self.cycles)
            .value("strategy", self.strategy)
            .option("good-cycles", self.good_cycles)
            .flag("lenient-quality", self.lenient_quality)
            .option("drives-off-at", self.drives_off_at)
            .option("drives-off-for", self.drives_off_for)
            .option("drop-start", self.drop_start)
            .option("drop-count", self.drop_count)
            .option("drop-prob", self.drop_prob)
            .option("corrupt-prob", self.corrupt_prob)
            .value("latency-ms", self.latency_ms)
            .value("jitter-ms", self.jitter_ms)
            .value("seed", self.seed)
            .choice("wrench-frame", self.wrench_frame)
            .option("task", self.task.as_ref().map(|p| p.display()))
            .option("instance", self.instance.as_ref())
            .with(self.mounting.to_args())
            .value("seed-joints", self.seed_joints)
            .value("poll-us", self.poll_us)
            .value("rt-priority", self.rt_priority)
            .option("cpu", self.cpu)
            .value("clock", self.clock.name())
            .option("parent-pid", self.parent_pid)
            .option("timing", self.timing.as_ref().map(|p| p.display()))
            .into_args()
    }

    /// The emulator configuration (the start joints are set later for `--task`).
    pub fn krc_config(&self) -> KrcConfig {
        let defaults = KrcConfig::default();
        let drop_answers = match (self.drop_prob, self.drop_start, self.drop_count) {
            (Some(probability), _, _) => Schedule::Random { probability },
            (None, Some(start_cycle), Some(count)) => Schedule::Burst { start_cycle, count },
            _ => Schedule::Never,
        };
        KrcConfig {
            cycle_time_ms: self.cycle_ms,
            strategy: Strategy::from_krl_number(self.strategy).unwrap_or(defaults.strategy),
            good_cycles_to_command: self.good_cycles.unwrap_or(defaults.good_cycles_to_command),
            quality: if self.lenient_quality {
                lenient_quality()
            } else {
                defaults.quality
            },
            initial_joints: self.seed_joints.0,
            tcp_wrench_frame: match self.wrench_frame {
                WrenchFrameArg::Flange => TcpWrenchFrame::Flange,
                WrenchFrameArg::Base => TcpWrenchFrame::Base,
            },
            faults: FaultConfig {
                seed: self.seed,
                drop_answers,
                added_latency_s: self.latency_ms * 1e-3,
                latency_jitter_s: self.jitter_ms * 1e-3,
                corrupt_msr: self.corrupt_prob.map_or(Schedule::Never, |probability| {
                    Schedule::Random { probability }
                }),
                corruption: Corruption::DatagramId,
                drives_off: self.drives_off_at.zip(self.drives_off_for).map(
                    |(start_cycle, cycles)| PowerCut {
                        start_cycle,
                        cycles,
                    },
                ),
                ..FaultConfig::default()
            },
            ..defaults
        }
    }
}

/// Prints what changed since the last cycle.
struct Reporter {
    state: InterfaceState,
    fallbacks: usize,
    cycles_per_report: u64,
}

impl Reporter {
    fn observe(&mut self, emu: &KrcEmulator, datagram: &MsrDatagram) {
        let msr = &datagram.msr;
        let t = msr.intf.timestamp;
        if emu.fallbacks().len() > self.fallbacks {
            self.fallbacks = emu.fallbacks().len();
            if let Some(f) = emu.last_fallback() {
                let s = msr.intf.stat;
                tracing::warn!(
                    "fallback at {f} (link: answer rate {:.2}, latency {:.3} ms, jitter {:.3} ms, \
                     misses {})",
                    s.answer_rate,
                    s.latency * 1e3,
                    s.jitter * 1e3,
                    s.miss_counter
                );
            }
        }
        if msr.intf.state != self.state {
            self.state = msr.intf.state;
            tracing::info!("t = {t:.3} s: interface now {:?}", self.state);
        }
        if emu.cycle().is_multiple_of(self.cycles_per_report) {
            let s = msr.intf.stat;
            tracing::info!(
                "t = {t:.3} s: {:?}, quality {}, answer rate {:.2}, latency {:.3} ms, \
                 jitter {:.3} ms, misses {}",
                self.state,
                quality_name(msr.intf.quality),
                s.answer_rate,
                s.latency * 1e3,
                s.jitter * 1e3,
                s.miss_counter
            );
        }
    }
}

/// The world, its ground-truth topic, and what went wrong feeding the emulator from it.
struct Environment {
    coupling: WorldCoupling,
    truth: Option<Outbox<ObjectPoses>>,
    cycle: u64,
    cycle_ns: u64,
    reported_wrench: bool,
    reported_truth: bool,
}

impl Environment {
    /// Steps the world to the arm's new pose, publishes the ground truth, and returns the
    /// sensed wrench for the emulator to report.
    fn step(&mut self, q: &[f64; 7]) -> Option<[f64; 6]> {
        let wrench = self.coupling.step(&JointVector::from(*q));
        if let Some(truth) = &self.truth {
            let poses = self
                .coupling
                .object_poses(self.cycle, self.cycle.saturating_mul(self.cycle_ns));
            if let Err(e) = truth.send(poses) {
                if !self.reported_truth {
                    self.reported_truth = true;
                    tracing::error!("cannot publish the ground truth: {e:#}");
                }
            }
        }
        self.cycle += 1;
        if wrench
            .iter()
            .all(|w| w.is_finite() && w.abs() <= MAX_WRENCH)
        {
            Some(wrench)
        } else {
            if !self.reported_wrench {
                self.reported_wrench = true;
                tracing::error!(
                    "the simulated contact wrench {wrench:?} is not reportable; keeping the last"
                );
            }
            None
        }
    }
}

/// The emulator process: set up, then run until `--cycles` or a termination signal.
pub fn main_with(args: KrcSimArgs) -> Result<()> {
    runtime::logging::init("krc-sim");
    if args.clock == ClockMode::Lockstep {
        bail!("krc-sim emulates a real-time controller: it runs with --clock realtime only");
    }
    signals::install();
    if let Some(parent) = args.parent_pid {
        if !signals::die_with_parent(parent) {
            bail!("krc-sim: the launching process {parent} is already gone");
        }
    }
    // Also sets a 1 ns timer slack with either option, which makes the socket polls (and so
    // the measured latencies) fine-grained.
    runtime::rt::apply(
        "krc-sim",
        &runtime::rt::RtRequest {
            fifo_priority: (args.rt_priority > 0).then_some(args.rt_priority),
            cpu: args.cpu,
            lock_memory: args.rt_priority > 0,
            // Sharing the machine with the stack, the emulated KRC's link suffered whenever
            // deep idle states were held off; a real KRC is a machine of its own.
            hold_dma_latency: false,
        },
    );
    let mut config = args.krc_config();
    let mounting = args.mounting.mounting().map_err(anyhow::Error::msg)?;
    // The node must outlive the ground-truth topic: declared first, dropped last.
    let mut _node = None;
    let mut environment = None;
    if let Some(path) = &args.task {
        let task = load_task_file(path)?;
        let scene = task.scene();
        let seed = JointVector::from(args.seed_joints.0);
        config.initial_joints = start_joints(scene, &mounting, &seed)?.into();
        let coupling = WorldCoupling::new(scene, mounting, config.cycle_time_s())?;
        let truth = match &args.instance {
            Some(instance) => {
                let n = runtime::ipc::node("krc-sim", instance)?;
                let topic = Topics::new(instance).object_poses();
                let outbox = Outbox::open(&n, &topic, TopicKind::Cyclic)?;
                _node = Some(n);
                Some(outbox)
            }
            None => None,
        };
        environment = Some(Environment {
            coupling,
            truth,
            cycle: 0,
            cycle_ns: u64::from(config.cycle_time_ms) * 1_000_000,
            reported_wrench: false,
            reported_truth: false,
        });
    }
    let mut emu = KrcEmulator::new(config).context("invalid emulator configuration")?;
    let udp = UdpConfig {
        bind: SocketAddr::new(args.local_ip, args.local_port),
        remote: SocketAddr::new(args.remote, args.port),
        max_cycles: args.cycles,
        poll_interval: std::time::Duration::from_micros(args.poll_us.max(1)),
    };
    let runner = LoopbackRunner::bind(udp.clone())?;
    tracing::info!(
        "emulated KRC {} -> {}, cycle {} ms{}",
        runner.local_addr()?,
        udp.remote,
        args.cycle_ms,
        match &args.task {
            Some(path) => format!(", world of {}", path.display()),
            None => String::new(),
        }
    );
    let mut reporter = Reporter {
        state: InterfaceState::Monitor,
        fallbacks: 0,
        cycles_per_report: u64::from(1000 / args.cycle_ms.max(1)).max(1),
    };
    let mut latencies = LatencyHistogram::new();
    let mut timing = args
        .timing
        .as_ref()
        .map(|_| CycleLog::new(args.cycles.unwrap_or(0)));
    let start = Instant::now();
    // The emulator counts seconds from `start`; the log puts them on CLOCK_MONOTONIC, the
    // remote's clock. Two clock reads apart, at the emulator's real-time priority.
    let epoch_ns = now_ns().saturating_sub(start.elapsed().as_nanos() as u64);
    let result = runner.run_from(
        start,
        &mut emu,
        &signals::stop_requested,
        |q| environment.as_mut().and_then(|env| env.step(q)),
        |emu, d| {
            if let Some(latency) = emu.last_answer_latency_s() {
                latencies.record(latency);
            }
            if let Some(log) = timing.as_mut() {
                log.observe(emu, d, epoch_ns);
            }
            reporter.observe(emu, d);
        },
    );
    let summary = result?;
    tracing::info!("{summary:?}, {:?}", emu.counters());
    tracing::info!("{}", latencies.summary());
    if let (Some(log), Some(path)) = (timing, &args.timing) {
        log.log.write(path)?;
    }
    Ok(())
}

/// The per-cycle log of `--timing`.
struct CycleLog {
    log: Log<KrcCycle>,
}

impl CycleLog {
    fn new(cycles: u64) -> Self {
        Self {
            log: Log::with_capacity(usize::try_from(cycles).unwrap_or(0)),
        }
    }

    /// After each measurement is sent: its record, and the answer to the one before (the
    /// cycle this measurement closed). An answer is stamped at the kernel's receive time,
    /// its latency counted from the send (no latency is injected in a timed run).
    fn observe(&mut self, emu: &KrcEmulator, datagram: &MsrDatagram, epoch_ns: u64) {
        let ns = |s: f64| epoch_ns + (s * 1e9).round() as u64;
        // The emulator's cycle counter has already moved on to the next measurement.
        let Some(cycle) = emu.cycle().checked_sub(1) else {
            return;
        };
        let cycle = usize::try_from(cycle).unwrap_or(usize::MAX);
        if let (Some(before), Some(latency_s)) = (cycle.checked_sub(1), emu.last_answer_latency_s())
        {
            if let Some(record) = self.log.existing(before) {
                record.cmd_received_ns = record.msr_sent_ns + (latency_s * 1e9).round() as u64;
            }
        }
        let msr = &datagram.msr;
        if let Some(record) = self.log.at(cycle) {
            *record = KrcCycle {
                seq: u64::from(msr.header.send_seq_count),
                msr_sent_ns: emu.last_sent_at_s().map_or(0, ns),
                cmd_received_ns: 0,
                quality: u64::from(msr.intf.quality.to_wire()),
                commanding: u64::from(msr.intf.state == InterfaceState::Command),
                fallbacks: emu.fallbacks().len() as u64,
            };
        }
    }
}
