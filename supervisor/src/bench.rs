//! `supervisor bench`: the latency bench. Runs the real stack in realtime mode with per-cycle
//! timestamps, then the bare baselines with the same real-time settings, wait strategy and
//! cores, and reports the distributions, the ratios stack/baseline and the targets.
//!
//! The baselines run as child processes of this same executable (`bench --peer ...`), so that
//! each has its own real-time setup, as the stack's services do. Nothing is logged per cycle:
//! the plant and the baseline loops keep their timestamps in memory and write them once at
//! the end, into the run directory, where this process reads them.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use bench::analysis::{analyse, analyse_runs, LoopStats};
use bench::baseline::{initiator, responder, timer_loop};
use bench::beside::Beside;
use bench::report::{BenchConfig, BenchReport, LockstepSpeed, Loops, RtInForce};
use bench::spread::RunSpread;
use bench::udp::{free_ports, Udp};
use runtime::ipc::{Inbox, Outbox, TopicKind};
use runtime::rt::{CoreMap, RtRequest, CONTROLLER_PRIORITY, PLANT_PRIORITY};
use runtime::timing::CycleTiming;
use runtime::wait::{WaitSettings, WaitStrategy, DEFAULT_POLL_OFFSET_US, DEFAULT_SPIN_US};
use runtime::{signals, ClockMode};
use shared_types::schema::{default_task, load_task_file, ResolvedTask};
use shared_types::Topics;

use crate::bench_fri::{bench_fri, remote_peer, FriCores};
use crate::children::{self, own_pid, with_defaults, Placement};
use crate::claim::claim_instance;
use crate::launch::{fresh_instance, own_executable, Services};
use crate::run::{run, RunOptions};
use crate::sequencer::{Step, Then, Verdict};
use crate::stack::Stack;
use crate::terminal::Verbosity;

/// The plant's cycle in every loop of the bench.
pub(crate) const PERIOD: Duration = Duration::from_millis(1);
/// How long a loop may take to start answering before it counts as broken.
pub(crate) const STARTUP: Duration = Duration::from_secs(20);
/// How long the plant may take, after its last state, to write its timing log and exit.
const PLANT_LOG_GRACE: Duration = Duration::from_secs(10);

/// The plant a bench measures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum BenchPlant {
    /// The simulated plant: its loop against the bare timer loop, ping-pong and UDP loop.
    Sim,
    /// The FRI loop: KRC emulator, FRI driver and controller, against a bare FRI remote.
    Fri,
}

/// Command line of `supervisor bench`.
#[derive(Debug, Clone, clap::Args)]
pub struct BenchArgs {
    /// The plant whose loop is measured.
    #[arg(long, value_enum, default_value_t = BenchPlant::Sim)]
    pub plant: BenchPlant,
    /// Cycles of each loop (the stack and each baseline), at 1 kHz, over all runs.
    #[arg(long, default_value_t = 60_000)]
    pub cycles: u64,
    /// Runs: each loop runs `cycles / runs` cycles per run, the loops in turn in each, so
    /// that the host's stalls fall on all of them alike; the report gives the spread.
    #[arg(long, default_value_t = 3)]
    pub runs: u64,
    /// FRI: judge the emulated link with the emulator's strict quality thresholds instead
    /// of the lenient ones `supervisor run --plant fri` uses on a shared machine.
    #[arg(long)]
    pub strict_quality: bool,
    /// How every process waits for its message: `event`, `spin`, `spin-event` or `poll`.
    /// (The services take it as `--wait-strategy`, which the bench's own peers accept too.)
    #[arg(long, alias = "wait-strategy", default_value_t = WaitSettings::default().strategy)]
    pub wait: WaitStrategy,
    /// `spin-event`: busy-poll window, µs.
    #[arg(long, default_value_t = DEFAULT_SPIN_US)]
    pub spin_us: u64,
    /// `poll`: when the controller reads the state, µs after the plant's tick.
    #[arg(long, default_value_t = DEFAULT_POLL_OFFSET_US)]
    pub poll_offset_us: u64,
    /// The command deadline after each tick, µs.
    #[arg(long, default_value_t = sim_plant::plant::DEFAULT_COMMAND_DEADLINE_US)]
    pub deadline_us: u64,
    /// Core layout: `split` (plant and controller on CPUs of their own; the default with two
    /// or more CPUs), `shared` (one CPU for both), `none` (unpinned), or `plant=N,controller=M`;
    /// with `--plant fri`, `none` or `krc=N,driver=M,controller=K` (default: the driver on the
    /// emulator's CPU, the controller on the other).
    #[arg(long)]
    pub cores: Option<String>,
    /// Background CPU load: this many ordinary processes burning CPU during the loops.
    #[arg(long, default_value_t = 0)]
    pub load: usize,
    /// The task the stack runs (default: the built-in default task).
    #[arg(long)]
    pub task: Option<PathBuf>,
    /// Also write the report as JSON here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print the report as JSON instead of the table.
    #[arg(long)]
    pub json: bool,
    /// Leave out the lockstep speed measurement.
    #[arg(long)]
    pub no_lockstep: bool,
    /// Serve the stack's run live to Foxglove on this address while it is measured (the
    /// recorder's process, as `run --foxglove` starts it), to see that the live view costs
    /// the loop nothing: each run then also measures the stack without it, and the report
    /// sets the two side by side.
    #[arg(long, value_name = "ADDR")]
    pub foxglove: Option<std::net::SocketAddr>,
    /// Run the ROS 2 bridge beside the measured stack, publishing every state (rate 0) to
    /// DDS domain `--ros2-domain`, to see what publishing to ROS 2 costs the loop. DDS
    /// discovers by multicast: on a shared machine run the bench in a network namespace.
    /// Each run then also measures the stack without it, as with `--foxglove`.
    #[arg(long)]
    pub ros2: bool,
    /// The DDS domain of `--ros2`.
    #[arg(long, default_value_t = 0)]
    pub ros2_domain: u16,
    /// (internal) Run one baseline process: `timer`, `ipc-initiator`, `ipc-responder`,
    /// `udp-initiator`, `udp-responder`, `fri-remote` or `load`.
    #[arg(long, hide = true)]
    pub peer: Option<String>,
    /// (internal) The peer's CPU.
    #[arg(long, hide = true)]
    pub cpu: Option<usize>,
    /// (internal) The peer's SCHED_FIFO priority.
    #[arg(long, hide = true)]
    pub rt_priority: Option<i32>,
    /// (internal) Where the peer writes its timing log.
    #[arg(long, hide = true)]
    pub timing: Option<PathBuf>,
    /// (internal) Where the peer writes its real-time measures.
    #[arg(long, hide = true)]
    pub rt_report: Option<PathBuf>,
    /// (internal) The peer's iceoryx2 instance.
    #[arg(long, hide = true)]
    pub instance: Option<String>,
    /// (internal) UDP peers: `LOCAL,PEER` ports (the FRI remote: its port alone).
    #[arg(long, hide = true)]
    pub ports: Option<String>,
    /// (internal) Stop when this process is gone.
    #[arg(long, hide = true)]
    pub parent_pid: Option<i32>,
}

impl BenchArgs {
    fn wait_settings(&self) -> WaitSettings {
        WaitSettings {
            strategy: self.wait,
            spin: Duration::from_micros(self.spin_us),
            poll_offset: Duration::from_micros(self.poll_offset_us),
        }
    }

    /// The command line these arguments are parsed from.
    pub fn to_args(&self) -> Vec<String> {
        runtime::service::CommandLine::default()
            .choice("plant", self.plant)
            .value("cycles", self.cycles)
            .value("runs", self.runs)
            .flag("strict-quality", self.strict_quality)
            .value("wait", self.wait)
            .value("spin-us", self.spin_us)
            .value("poll-offset-us", self.poll_offset_us)
            .value("deadline-us", self.deadline_us)
            .option("cores", self.cores.as_ref())
            .value("load", self.load)
            .option("task", self.task.as_ref().map(|p| p.display()))
            .option("out", self.out.as_ref().map(|p| p.display()))
            .flag("json", self.json)
            .flag("no-lockstep", self.no_lockstep)
            .option("foxglove", self.foxglove)
            .flag("ros2", self.ros2)
            .value("ros2-domain", self.ros2_domain)
            .option("peer", self.peer.as_ref())
            .option("cpu", self.cpu)
            .option("rt-priority", self.rt_priority)
            .option("timing", self.timing.as_ref().map(|p| p.display()))
            .option("rt-report", self.rt_report.as_ref().map(|p| p.display()))
            .option("instance", self.instance.as_ref())
            .option("ports", self.ports.as_ref())
            .option("parent-pid", self.parent_pid)
            .into_args()
    }

    /// Every loop process waits as these arguments say.
    fn set_wait(&self, peer: &mut BenchArgs) {
        peer.wait = self.wait;
        peer.spin_us = self.spin_us;
        peer.poll_offset_us = self.poll_offset_us;
    }

    /// Cycles of each loop in one run.
    pub(crate) fn cycles_per_run(&self) -> u64 {
        self.cycles.div_ceil(self.runs.max(1))
    }

    /// The command line that repeats this run.
    pub(crate) fn command_line(&self, cores: &str) -> String {
        let mut line = match self.plant {
            BenchPlant::Sim => format!(
                "supervisor bench --cycles {} --runs {} --wait {} --spin-us {} \
                 --poll-offset-us {} --deadline-us {} --cores {cores}",
                self.cycles,
                self.runs,
                self.wait,
                self.spin_us,
                self.poll_offset_us,
                self.deadline_us
            ),
            BenchPlant::Fri => format!(
                "supervisor bench --plant fri --cycles {} --runs {} --cores {cores}{}",
                self.cycles,
                self.runs,
                if self.strict_quality {
                    " --strict-quality"
                } else {
                    ""
                }
            ),
        };
        if self.load > 0 {
            line.push_str(&format!(" --load {}", self.load));
        }
        if let Some(task) = &self.task {
            line.push_str(&format!(" --task {}", task.display()));
        }
        line
    }
}

/// `supervisor bench` as a command of its own: for the defaults of its arguments.
#[derive(Debug, clap::Parser)]
#[command(name = "bench")]
struct Bench {
    #[command(flatten)]
    args: BenchArgs,
}

/// A bench peer's arguments: the peer, its real-time settings and instance, the supervisor as
/// its parent; the rest at their defaults.
pub(crate) fn peer(
    name: &str,
    rt_priority: Option<i32>,
    cpu: Option<usize>,
    instance: &str,
) -> Result<BenchArgs> {
    let mut args = with_defaults::<Bench>(Vec::new())?.args;
    args.peer = Some(name.to_string());
    args.rt_priority = rt_priority;
    args.cpu = cpu;
    args.instance = Some(instance.to_string());
    args.parent_pid = Some(own_pid());
    Ok(args)
}

/// Run `supervisor bench` (or one of its peers).
pub fn main_with(args: BenchArgs) -> ExitCode {
    if let Some(peer) = args.peer.clone() {
        return runtime::service::exit_code(run_peer(&peer, &args));
    }
    runtime::logging::init("bench");
    signals::install();
    let task = match &args.task {
        Some(path) => match load_task_file(path) {
            Ok(task) => task,
            Err(e) => {
                eprintln!("error: {e}");
                return ExitCode::from(crate::EXIT_BAD_INPUT);
            }
        },
        None => default_task(),
    };
    if args.runs == 0 || args.cycles < args.runs {
        eprintln!(
            "error: --runs must be at least 1 and --cycles at least --runs (got {} cycles in {} \
             runs)",
            args.cycles, args.runs
        );
        return ExitCode::from(crate::EXIT_BAD_INPUT);
    }
    let cpus = runtime::rt::allowed_cpus();
    let outcome = match args.plant {
        BenchPlant::Sim => {
            let cores = match args.cores.as_deref() {
                Some(text) => CoreMap::parse(text, &cpus),
                None => Ok(CoreMap::default_for(&cpus)),
            };
            match cores {
                Ok(cores) => bench(&args, &task, cores, cpus).map(|r| (r.table(), to_json(&r))),
                Err(e) => return bad_input(&e),
            }
        }
        BenchPlant::Fri => {
            if args.load > 0 {
                return bad_input(
                    "--load is for the sim plant's loops; the FRI loop runs without background load",
                );
            }
            let cores = match args.cores.as_deref() {
                Some(text) => FriCores::parse(text, &cpus),
                None => Ok(FriCores::default_for(&cpus)),
            };
            match cores {
                Ok(cores) => in_claimed_dir(|exe, dir| bench_fri(&args, &task, cores, exe, dir))
                    .map(|r| (r.table(), to_json(&r))),
                Err(e) => return bad_input(&e),
            }
        }
    };
    match outcome {
        Ok((table, json)) => {
            if args.json {
                println!("{json}");
            } else {
                print!("{table}");
            }
            if let Some(path) = &args.out {
                if let Err(e) = std::fs::write(path, json) {
                    eprintln!("error: cannot write {}: {e}", path.display());
                    return ExitCode::from(crate::EXIT_STARTUP);
                }
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(crate::EXIT_STARTUP)
        }
    }
}

fn bad_input(e: &str) -> ExitCode {
    eprintln!("error: {e}");
    ExitCode::from(crate::EXIT_BAD_INPUT)
}

fn to_json(report: &impl serde::Serialize) -> String {
    serde_json::to_string_pretty(report).unwrap_or_default()
}

/// Run `f` with this executable and a claimed run directory for the bench's scratch files,
/// removed with the claim.
fn in_claimed_dir<T>(f: impl FnOnce(&Path, &Path) -> Result<T>) -> Result<T> {
    let exe = own_executable()?;
    let claim = claim_instance(&fresh_instance())?;
    let result = f(&exe, claim.dir());
    drop(claim);
    result
}

/// The whole bench: stack, baselines, lockstep speed, report.
fn bench(
    args: &BenchArgs,
    task: &ResolvedTask,
    cores: CoreMap,
    cpus: Vec<usize>,
) -> Result<BenchReport> {
    in_claimed_dir(|exe, dir| bench_in(args, task, cores, cpus, exe, dir))
}

/// [`bench`] in its run directory.
fn bench_in(
    args: &BenchArgs,
    task: &ResolvedTask,
    cores: CoreMap,
    cpus: Vec<usize>,
    exe: &Path,
    dir: &Path,
) -> Result<BenchReport> {
    let instance = fresh_instance();
    let mut notes = Vec::new();
    if cores.is_shared() && matches!(args.wait, WaitStrategy::Spin | WaitStrategy::SpinEvent) {
        notes.push(
            "plant and controller share a CPU while busy-polling: the poller starves the \
             process it waits for until its window or deadline ends"
                .to_string(),
        );
    }

    let mut load = Services::default();
    for _ in 0..args.load {
        load.launch(exe, &peer("load", None, None, &instance)?)?;
    }
    // The supervisor's own wake-ups (its 5 ms health polls, the node listing every 100 ms)
    // stay off the plant's CPU: on the controller's, which idles most of the cycle, and where
    // the controller outranks it. After the load processes started, which stay unpinned.
    if let Some(cpu) = cores.controller.filter(|_| !cores.is_shared()) {
        runtime::rt::apply(
            "supervisor",
            &RtRequest {
                cpu: Some(cpu),
                ..Default::default()
            },
        );
    }
    let result = (|| -> Result<BenchReport> {
        let mut held = None;
        let mut block = args.clone();
        block.cycles = args.cycles_per_run();
        let mut runs = Runs::default();
        let mut rt = Vec::new();
        // With a service beside the loop, each round also runs the stack alone, first in
        // every other round, so that the machine's drift falls on both alike.
        let service = beside_service(args);
        let alone_block = service.is_some().then(|| BenchArgs {
            foxglove: None,
            ros2: false,
            ..block.clone()
        });
        let mut alone_runs = Vec::new();
        // The runs alone note what the runs with the service note, less the service.
        let mut alone_notes = Vec::new();
        // The loops in turn, block by block: a burst of host stalls falls on all of them.
        for round in 0..args.runs {
            let alone_first = round % 2 == 1;
            let mut run_alone = || -> Result<()> {
                if let Some(alone) = &alone_block {
                    let (records, _) =
                        run_stack(alone, task, cores, exe, dir, &mut alone_notes, &mut None)?;
                    alone_runs.push(records);
                }
                Ok(())
            };
            if alone_first {
                run_alone()?;
            }
            let mut held_now = None;
            let stack = run_stack(&block, task, cores, exe, dir, &mut notes, &mut held_now)?;
            held = Some(held.unwrap_or(0) + held_now.unwrap_or(0));
            if !alone_first {
                run_alone()?;
            }
            let timer = run_timer(&block, cores, exe, dir)?;
            let ipc = run_pair(&block, cores, exe, dir, "ipc")?;
            let udp = run_pair(&block, cores, exe, dir, "udp")?;
            if round == 0 {
                rt.extend(stack.1);
                rt.extend(timer.1);
                rt.extend(ipc.1);
                rt.extend(udp.1);
            }
            runs.stack.push(stack.0);
            runs.timer.push(timer.0);
            runs.ipc.push(ipc.0);
            runs.udp.push(udp.0);
        }
        let lockstep = if args.no_lockstep {
            None
        } else {
            // Measured without the background load: it is the simulation's speed that is
            // asked for, not the machine's under load.
            load.stop_all(Duration::from_secs(2));
            Some(lockstep_speed(task, exe, dir)?)
        };
        let mut report = BenchReport::new(
            BenchConfig {
                cycles: block.cycles * args.runs,
                runs: args.runs,
                wait: args.wait.name().to_string(),
                spin_us: args.spin_us,
                poll_offset_us: args.poll_offset_us,
                deadline_us: args.deadline_us,
                core_map: cores.to_string(),
                load: args.load,
                cpus,
                command: args.command_line(&cores.to_string()),
            },
            rt,
            Loops {
                stack: analyse_runs(&runs.stack),
                timer: analyse_runs(&runs.timer),
                ipc: analyse_runs(&runs.ipc),
                udp: analyse_runs(&runs.udp),
            },
            lockstep,
            notes.clone(),
        );
        report.plant_held = held;
        report.spread = runs.spread();
        // Each run of the stack notes the same services: once is enough.
        let mut seen = std::collections::HashSet::new();
        report.notes.retain(|note| seen.insert(note.clone()));
        if let Some(service) = service {
            report.set_beside(Beside::new(&service, &alone_runs, &runs.stack));
        }
        Ok(report)
    })();
    load.stop_all(Duration::from_secs(2));
    result
}

/// What runs beside the measured loop, if anything: then the bench also measures the stack
/// without it.
fn beside_service(args: &BenchArgs) -> Option<String> {
    let mut services = Vec::new();
    if let Some(address) = args.foxglove {
        services.push(format!("the Foxglove live view on ws://{address}"));
    }
    if args.ros2 {
        services.push(format!(
            "the ROS 2 bridge (every state, DDS domain {})",
            args.ros2_domain
        ));
    }
    (!services.is_empty()).then(|| services.join(" and "))
}

/// Every run's records, per loop.
#[derive(Default)]
struct Runs {
    stack: Vec<Vec<CycleTiming>>,
    timer: Vec<Vec<CycleTiming>>,
    ipc: Vec<Vec<CycleTiming>>,
    udp: Vec<Vec<CycleTiming>>,
}

impl Runs {
    /// The key figures of each run: the stack's sense → command against the ping-pong's
    /// round trip, and their late answers.
    fn spread(&self) -> Vec<RunSpread> {
        let each = |runs: &[Vec<CycleTiming>]| -> Vec<LoopStats> {
            runs.iter().map(|r| analyse(r)).collect()
        };
        let (stack, timer, ipc) = (each(&self.stack), each(&self.timer), each(&self.ipc));
        let per_10k = |l: &LoopStats| l.deadline_misses as f64 * 1e4 / l.cycles.max(1) as f64;
        let figure = |name: &str, of: &[LoopStats], f: &dyn Fn(&LoopStats) -> f64| {
            RunSpread::new(name, of.iter().map(f).collect())
        };
        vec![
            figure("stack sense → command p50 (µs)", &stack, &|l| {
                l.round_trip.p50_us
            }),
            figure("stack sense → command p99 (µs)", &stack, &|l| {
                l.round_trip.p99_us
            }),
            figure("ping-pong round trip p50 (µs)", &ipc, &|l| {
                l.round_trip.p50_us
            }),
            figure("ping-pong round trip p99 (µs)", &ipc, &|l| {
                l.round_trip.p99_us
            }),
            figure("stack plant lateness p50 (µs)", &stack, &|l| {
                l.lateness.p50_us
            }),
            figure("bare timer lateness p50 (µs)", &timer, &|l| {
                l.lateness.p50_us
            }),
            figure("stack late commands per 10k", &stack, &per_10k),
            figure("ping-pong late answers per 10k", &ipc, &per_10k),
        ]
    }
}

/// A loop's records and its processes' real-time measures.
type Measured = (Vec<CycleTiming>, Vec<RtInForce>);

pub(crate) fn rt_of(process: &str, path: &Path) -> RtInForce {
    RtInForce {
        process: process.to_string(),
        measures: std::fs::read_to_string(path)
            .unwrap_or_else(|e| format!("unknown ({}: {e})", path.display())),
    }
}

/// The real stack in realtime mode: plant and controller with the bench's settings, the
/// task's actions driven as `supervisor run` drives them, until the plant has run its cycles.
fn run_stack(
    args: &BenchArgs,
    task: &ResolvedTask,
    cores: CoreMap,
    exe: &Path,
    dir: &Path,
    notes: &mut Vec<String>,
    held: &mut Option<u64>,
) -> Result<Measured> {
    let instance = fresh_instance();
    if let Err(e) = runtime::ipc::clean_up_dead_nodes() {
        tracing::warn!("could not clean up dead iceoryx2 nodes: {e:#}");
    }
    // The same subscribers as `supervisor run`, so that the plant notifies as many listeners.
    let robot = shared_types::robot::RobotFile::default();
    let mut stack = Stack::open(task, &robot, &instance, dir, ClockMode::Realtime)?;
    let timing = dir.join("stack-timing.csv");
    let plant_rt = dir.join("plant.rt");
    let controller_rt = dir.join("controller.rt");
    let spec = stack.spec().clone();
    let placed = |rt_priority, cpu| Placement {
        rt_priority,
        cpu,
        wait: Some(args.wait_settings()),
        keep_idle_states: false,
    };
    let mut plant = children::plant(&spec, placed(PLANT_PRIORITY, cores.plant), None)?;
    plant.service.rt_report = Some(plant_rt.clone());
    plant.cycles = Some(args.cycles);
    plant.timing = Some(timing.clone());
    plant.deadline_us = args.deadline_us;
    let mut controller = children::controller(&spec, placed(CONTROLLER_PRIORITY, cores.controller));
    controller.service.rt_report = Some(controller_rt.clone());
    if let Some(address) = args.foxglove {
        let cpu = children::recorder_cpu(cores.plant, &runtime::rt::allowed_cpus());
        stack.launch(exe, &children::recorder(&spec, None, Some(address), cpu))?;
        if !recorder::wait_until_ready(&spec.instance, STARTUP)? {
            bail!(
                "the live view did not come up within {} s",
                STARTUP.as_secs()
            );
        }
        notes.push(format!("served live to Foxglove on ws://{address}"));
    }
    if args.ros2 {
        let cpu = children::recorder_cpu(cores.plant, &runtime::rt::allowed_cpus());
        let mut bridge = children::ros2_bridge(&spec, cpu);
        bridge.rate_hz = 0.0;
        bridge.domain_id = args.ros2_domain;
        stack.launch(exe, &bridge)?;
        notes.push(format!(
            "every state published to ROS 2 (DDS domain {}) by the bridge",
            args.ros2_domain
        ));
    }
    stack.launch(exe, &plant)?;
    stack.launch(exe, &controller)?;
    if let Some(index) = drive_stack(&mut stack, args.cycles, "plant")? {
        notes.push(format!(
            "the task's action {} failed during the stack run (the loop went on holding still)",
            index + 1
        ));
    }
    // The controller stops on the plant's last state.
    stack.services.stop_all(Duration::from_secs(3));
    // The plant's last state carries its final counts; a read error only loses them.
    let _ = stack.watch.poll();
    if let Some(state) = stack.watch.last_state {
        *held = Some(state.commands_missed);
        if state.commands_rejected > 0 {
            notes.push(format!(
                "the plant rejected {} commands",
                state.commands_rejected
            ));
        }
    }
    let records = runtime::timing::read(&timing)?;
    Ok((
        records,
        vec![
            rt_of("stack plant", &plant_rt),
            rt_of("stack controller", &controller_rt),
        ],
    ))
}

/// Drive the task's actions until `clock` (the process that runs the loop's cycles: the
/// plant, or the KRC emulator) has run its cycles and exited. Once the sequence has its
/// verdict, the controller holds still for the rest of the cycles. Returns the index of the
/// action that failed, if one did.
pub(crate) fn drive_stack(
    stack: &mut Stack,
    cycles: u64,
    clock: &'static str,
) -> Result<Option<usize>> {
    let mut failed = None;
    let limit = Instant::now() + STARTUP + PERIOD * cycles as u32 * 2;
    if stack.start()?.is_some() {
        stack.hold()?;
    }
    loop {
        if signals::stop_requested() {
            bail!("interrupted");
        }
        if Instant::now() > limit {
            bail!("the stack did not finish {cycles} cycles in time");
        }
        // The clock writes its timing log before it exits, after its last cycle.
        if let Some((name, status)) = stack.services.poll_exit_cause(clock, PLANT_LOG_GRACE) {
            if name == clock && status.success() {
                return Ok(failed);
            }
            bail!("the {name} exited during the bench ({status})");
        }
        while let Some((step, _)) = stack.next_report()? {
            let Ok(Step::Ended {
                index,
                then: Then::Verdict(verdict),
                ..
            }) = step
            else {
                continue;
            };
            if let Verdict::Failed(_) = verdict {
                failed.get_or_insert(index);
            }
            stack.hold()?;
        }
        stack.watch.poll()?;
        stack.pause()?;
    }
}

/// Launch a bench peer with its role's real-time settings; `set` gives it the rest.
pub(crate) fn launch_peer(
    services: &mut Services,
    exe: &Path,
    instance: &str,
    (name, rt_priority, cpu): (&str, i32, Option<usize>),
    set: impl FnOnce(&mut BenchArgs),
) -> Result<()> {
    let mut args = peer(name, Some(rt_priority), cpu, instance)?;
    set(&mut args);
    services.launch(exe, &args)
}

/// Wait for every peer to exit by itself, within `limit`.
pub(crate) fn await_peers(services: &mut Services, count: usize, limit: Duration) -> Result<()> {
    let deadline = Instant::now() + limit;
    let mut exited = 0;
    while exited < count {
        if signals::stop_requested() {
            bail!("interrupted");
        }
        if Instant::now() > deadline {
            bail!("a baseline process did not finish in time");
        }
        match services.poll_exited() {
            Some((_, status)) if status.success() => exited += 1,
            Some((name, status)) => bail!("a baseline process ({name}) failed: {status}"),
            None => std::thread::sleep(Duration::from_millis(5)),
        }
    }
    Ok(())
}

/// Baseline (a): the bare timer loop, on the plant's CPU with the plant's settings.
fn run_timer(args: &BenchArgs, cores: CoreMap, exe: &Path, dir: &Path) -> Result<Measured> {
    let instance = fresh_instance();
    let timing = dir.join("timer.csv");
    let rt = dir.join("timer.rt");
    let mut services = Services::default();
    let role = ("timer", PLANT_PRIORITY, cores.plant);
    launch_peer(&mut services, exe, &instance, role, |peer| {
        peer.cycles = args.cycles;
        peer.timing = Some(timing.clone());
        peer.rt_report = Some(rt.clone());
    })?;
    await_peers(&mut services, 1, STARTUP + PERIOD * args.cycles as u32 * 2)?;
    Ok((
        runtime::timing::read(&timing)?,
        vec![rt_of("(a) timer loop", &rt)],
    ))
}

/// Baselines (b) and (c): the two-process loop over iceoryx2 (`ipc`) or UDP (`udp`), the
/// initiator with the plant's settings and CPU, the responder with the controller's.
pub(crate) fn run_pair(
    args: &BenchArgs,
    cores: CoreMap,
    exe: &Path,
    dir: &Path,
    transport: &str,
) -> Result<Measured> {
    let instance = fresh_instance();
    let timing = dir.join(format!("{transport}.csv"));
    let rt_a = dir.join(format!("{transport}-initiator.rt"));
    let rt_b = dir.join(format!("{transport}-responder.rt"));
    let (port_a, port_b) = free_ports()?;
    let common = |peer: &mut BenchArgs, ports: String, rt: &Path| {
        args.set_wait(peer);
        peer.deadline_us = args.deadline_us;
        peer.ports = Some(ports);
        peer.rt_report = Some(rt.to_path_buf());
    };
    let mut services = Services::default();
    // The responder first, so that it hears the first state.
    let responder = format!("{transport}-responder");
    let role = (responder.as_str(), CONTROLLER_PRIORITY, cores.controller);
    launch_peer(&mut services, exe, &instance, role, |peer| {
        common(peer, format!("{port_b},{port_a}"), &rt_b);
    })?;
    let initiator = format!("{transport}-initiator");
    let role = (initiator.as_str(), PLANT_PRIORITY, cores.plant);
    launch_peer(&mut services, exe, &instance, role, |peer| {
        common(peer, format!("{port_a},{port_b}"), &rt_a);
        peer.cycles = args.cycles;
        peer.timing = Some(timing.clone());
    })?;
    await_peers(
        &mut services,
        2,
        STARTUP * 2 + PERIOD * args.cycles as u32 * 2,
    )?;
    let name = match transport {
        "ipc" => "(b) iceoryx2 ping-pong",
        _ => "(c) UDP loop",
    };
    Ok((
        runtime::timing::read(&timing)?,
        vec![
            rt_of(&format!("{name} initiator"), &rt_a),
            rt_of(&format!("{name} responder"), &rt_b),
        ],
    ))
}

/// The default task's lockstep speed, through `supervisor run`'s own code.
fn lockstep_speed(task: &ResolvedTask, exe: &Path, dir: &Path) -> Result<LockstepSpeed> {
    let summary = lockstep_run(task, exe, None)?;
    // A second run records the TCP's path (the trace is written at the plant's exit, so the
    // first run's time carries none of it); the same path through the scene's world alone is
    // what lockstep would cost without IPC.
    let trace = dir.join("lockstep-trace.csv");
    lockstep_run(task, exe, Some(trace.clone()))?;
    let path = sim_plant::replay::read_tcp_path(&trace)?;
    let bare = sim_plant::replay::time_bare_steps(task.scene(), &path);
    let steps = path.len().saturating_sub(1).max(1) as f64;
    // The loop's own pace: the wall time from launch to the end also holds the processes'
    // start-up and shutdown, which a longer task would spread thinner.
    let cycle_us = summary.cycle_wall_us.unwrap_or_else(|| {
        summary.wall_s * 1e6 / (summary.simulated_s / task.scene().physics.dt).max(1.0)
    });
    let bare_step_us = bare.as_secs_f64() * 1e6 / steps;
    Ok(LockstepSpeed {
        simulated_s: summary.simulated_s,
        wall_s: summary.wall_s,
        speed_ratio: summary.speed_ratio,
        success: summary.success,
        cycle_us,
        bare_step_us,
        ipc_cost_ratio: (bare_step_us > 0.0).then(|| cycle_us / bare_step_us),
    })
}

/// One lockstep run of `task` through `supervisor run`'s own code, silent.
fn lockstep_run(
    task: &ResolvedTask,
    exe: &Path,
    trace: Option<PathBuf>,
) -> Result<crate::summary::Summary> {
    run(
        task,
        &RunOptions {
            clock: ClockMode::Lockstep,
            instance: None,
            trace,
            verbosity: Verbosity::Silent,
            service_exe: Some(exe.to_path_buf()),
            cpu: None,
            record: None,
            foxglove: None,
            plant: crate::run::PlantChoice::Sim,
            start_step: crate::health::DEFAULT_START_STEP,
            robot: Default::default(),
        },
    )
}

/// One baseline process: real-time setup as its role, then its loop.
fn run_peer(peer: &str, args: &BenchArgs) -> Result<()> {
    runtime::logging::init("bench");
    signals::install();
    if let Some(parent) = args.parent_pid {
        if !signals::die_with_parent(parent) {
            bail!("bench: the launching process {parent} is already gone");
        }
    }
    if peer == "load" {
        bench::load::burn(8 << 20);
        return Ok(());
    }
    let rt = runtime::rt::apply(
        peer,
        &RtRequest {
            fifo_priority: args.rt_priority.filter(|p| *p > 0),
            cpu: args.cpu,
            lock_memory: true,
            // The bare FRI remote stands in for the driver, which leaves the idle states
            // alone with the emulator on this machine (see `children::fri_driver`).
            hold_dma_latency: peer != "fri-remote",
        },
    );
    if let Some(path) = &args.rt_report {
        std::fs::write(path, rt.to_string())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    let wait = args.wait_settings();
    let deadline = Duration::from_micros(args.deadline_us);
    let timing = || {
        args.timing
            .clone()
            .context("a bench initiator needs --timing")
    };
    let ports = || -> Result<(u16, u16)> {
        let text = args.ports.as_deref().context("a UDP peer needs --ports")?;
        let (a, b) = text.split_once(',').context("--ports LOCAL,PEER")?;
        Ok((a.parse()?, b.parse()?))
    };
    match peer {
        "timer" => {
            let log = timer_loop(args.cycles, PERIOD);
            log.write(&timing()?, args.cycles)
        }
        "ipc-initiator" | "ipc-responder" => {
            let instance = args
                .instance
                .as_deref()
                .context("an iceoryx2 peer needs --instance")?;
            let topics = Topics::new(instance);
            let node = runtime::ipc::node(peer, instance)?;
            if peer == "ipc-initiator" {
                let mut tx = Outbox::open(&node, &topics.robot_state(), TopicKind::Cyclic)?;
                let mut rx = Inbox::open(&node, &topics.twist_command(), TopicKind::Cyclic)?;
                let (log, cycles) = initiator(
                    &mut tx,
                    &mut rx,
                    args.cycles,
                    &wait,
                    PERIOD,
                    deadline,
                    STARTUP,
                )?;
                log.write(&timing()?, cycles)
            } else {
                let mut tx = Outbox::open(&node, &topics.twist_command(), TopicKind::Cyclic)?;
                let mut rx = Inbox::open(&node, &topics.robot_state(), TopicKind::Cyclic)?;
                responder(&mut tx, &mut rx, &wait, PERIOD).map(|_| ())
            }
        }
        "udp-initiator" => {
            let (local, remote) = ports()?;
            let (mut tx, mut rx) = Udp::link(local, remote)?.split()?;
            let (log, cycles) = initiator(
                &mut tx,
                &mut rx,
                args.cycles,
                &wait,
                PERIOD,
                deadline,
                STARTUP,
            )?;
            log.write(&timing()?, cycles)
        }
        "udp-responder" => {
            let (local, remote) = ports()?;
            let (mut tx, mut rx) = Udp::link(local, remote)?.split()?;
            responder(&mut tx, &mut rx, &wait, PERIOD).map(|_| ())
        }
        "fri-remote" => {
            let port = args
                .ports
                .as_deref()
                .context("the FRI remote needs --ports PORT")?;
            let port = port.parse().context("--ports PORT")?;
            remote_peer(port, args.cycles, &timing()?)
        }
        other => bail!("unknown bench peer `{other}`"),
    }
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    #[test]
    fn bench_arguments_survive_their_command_line() {
        let parse = |line: &[&str]| {
            let line = std::iter::once("bench").chain(line.iter().copied());
            <super::Bench as clap::Parser>::parse_from(line)
        };
        let every_flag = parse(&[
            "--plant=fri",
            "--cycles=500",
            "--runs=2",
            "--strict-quality",
            "--wait=poll",
            "--spin-us=33",
            "--poll-offset-us=120",
            "--deadline-us=800",
            "--cores=plant=1,controller=0",
            "--load=2",
            "--task=/tmp/task.toml",
            "--out=/tmp/bench.json",
            "--json",
            "--no-lockstep",
            "--peer=ipc-initiator",
            "--cpu=1",
            "--rt-priority=80",
            "--timing=/tmp/t.csv",
            "--rt-report=/tmp/r.rt",
            "--instance=i",
            "--ports=5000,5001",
            "--parent-pid=12",
            "--foxglove=127.0.0.1:8765",
            "--ros2",
            "--ros2-domain=3",
        ]);
        runtime::service::check_round_trip(&[every_flag], |b| b.args.to_args()).unwrap();
    }

    #[test]
    fn a_peer_gets_its_role_and_the_defaults() {
        let peer = super::peer("timer", Some(80), Some(1), "i").unwrap();
        assert_eq!(peer.peer.as_deref(), Some("timer"));
        assert_eq!((peer.rt_priority, peer.cpu), (Some(80), Some(1)));
        assert_eq!(peer.cycles, 60_000);
        assert_eq!(peer.parent_pid, Some(std::process::id() as i32));
    }

    #[test]
    fn every_command_line_of_the_multi_call_executable_is_consistent() {
        // Shared service flags are flattened into every service's arguments: a name taken
        // twice only shows when that service starts, so check them all here.
        crate::Cli::command().debug_assert();
    }
}
