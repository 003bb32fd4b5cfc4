//! `supervisor bench --plant fri`: the hard-real-time path, measured. The KRC emulator on
//! loopback at 1 ms, the FRI driver and the controller run the default task with per-cycle
//! timestamps on every side; in the same run, in interleaved blocks, a bare FRI remote
//! answers the same emulator (the UDP path's physical minimum) and the bare iceoryx2
//! ping-pong runs the controller's two-process shape without the stack.

use std::fmt;
use std::path::Path;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use bench::fri::{analyse, FriRun};
use bench::fri_report::{FriBenchConfig, FriBenchReport};
use bench::report::RtInForce;
use bench::spread::RunSpread;
use krc_emulator::STATS_WINDOW;
use runtime::fri_timing::{self, KrcCycle, RemoteCycle};
use runtime::rt::{CoreMap, PLANT_PRIORITY};
use runtime::ClockMode;
use shared_types::schema::ResolvedTask;

use crate::bench::{await_peers, drive_stack, launch_peer, rt_of, run_pair, BenchArgs, PERIOD};
use crate::children::{self, StackSpec};
use crate::launch::{fresh_instance, Services};
use crate::run::{free_udp_port, PlantChoice};
use crate::stack::Stack;

/// After its last measurement, how long the bare remote waits before it takes the KRC as
/// gone and writes its log.
const REMOTE_SILENCE: Duration = Duration::from_millis(300);
/// Records the driver's log holds beyond the KRC's cycles (it answers until stopped).
const DRIVER_LOG_MARGIN: u64 = 5_000;

/// Where the three processes of the FRI loop run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FriCores {
    /// The KRC emulator.
    pub krc: Option<usize>,
    /// The FRI driver (and the bare remote in its place).
    pub driver: Option<usize>,
    /// The controller.
    pub controller: Option<usize>,
}

impl FriCores {
    /// The default for the CPUs this process may use: the driver on the emulator's CPU, the
    /// controller on the other. The emulator sleeps right after each send and the driver runs
    /// at once on the same CPU; across CPUs each measurement costs a wake-up (see
    /// docs/BENCHMARKS.md for the comparison of the maps).
    pub fn default_for(cpus: &[usize]) -> Self {
        match cpus {
            [] => Self {
                krc: None,
                driver: None,
                controller: None,
            },
            [only] => Self {
                krc: Some(*only),
                driver: Some(*only),
                controller: Some(*only),
            },
            [.., a, b] => Self {
                krc: Some(*a),
                driver: Some(*a),
                controller: Some(*b),
            },
        }
    }

    /// Parse `none` or `krc=N,driver=M,controller=K` (a role left out is not pinned),
    /// given the allowed CPUs.
    pub fn parse(text: &str, cpus: &[usize]) -> Result<Self, String> {
        let mut cores = Self {
            krc: None,
            driver: None,
            controller: None,
        };
        if text == "none" {
            return Ok(cores);
        }
        for part in text.split(',') {
            let (role, cpu) = part.split_once('=').ok_or_else(|| {
                format!("bad FRI core map `{text}`: expected none or krc=N,driver=M,controller=K")
            })?;
            let cpu: usize = cpu
                .trim()
                .parse()
                .map_err(|_| format!("bad CPU `{cpu}` in the core map `{text}`"))?;
            if !cpus.contains(&cpu) {
                return Err(format!(
                    "CPU {cpu} is not one this process may use ({cpus:?})"
                ));
            }
            let slot = match role.trim() {
                "krc" => &mut cores.krc,
                "driver" => &mut cores.driver,
                "controller" => &mut cores.controller,
                other => {
                    return Err(format!(
                        "unknown role `{other}` in the FRI core map (krc, driver, controller)"
                    ))
                }
            };
            *slot = Some(cpu);
        }
        Ok(cores)
    }

    /// The driver and the controller as the sim plant's map has them (for the ping-pong).
    fn as_pair(&self) -> CoreMap {
        CoreMap {
            plant: self.driver,
            controller: self.controller,
        }
    }
}

impl fmt::Display for FriCores {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let cpu = |c: Option<usize>| c.map_or("any".to_string(), |c| c.to_string());
        write!(
            f,
            "krc={},driver={},controller={}",
            cpu(self.krc),
            cpu(self.driver),
            cpu(self.controller)
        )
    }
}

/// What one block of the FRI stack left: its logs, its processes' measures, and the cycles
/// the driver's gate held still for want of a fresh command.
struct StackBlock {
    run: FriRun,
    rt: Vec<RtInForce>,
    held: Option<u64>,
}

/// The whole FRI bench: `args.runs` rounds of stack, bare remote and ping-pong.
pub(crate) fn bench_fri(
    args: &BenchArgs,
    task: &ResolvedTask,
    cores: FriCores,
    exe: &Path,
    dir: &Path,
) -> Result<FriBenchReport> {
    let per_run = args.cycles_per_run();
    let mut stacks = Vec::new();
    let mut bares = Vec::new();
    let mut pings = Vec::new();
    let mut rt = Vec::new();
    let mut notes = Vec::new();
    let mut held: Option<u64> = None;
    for round in 0..args.runs {
        let block = run_stack(args, task, cores, exe, dir, round, &mut notes)?;
        let bare = run_bare_remote(args, &block.spec, cores, exe, dir, round)?;
        let mut ping_args = args.clone();
        ping_args.cycles = per_run;
        // The controller of the FRI stack sleeps on events (`children::realtime_placements`).
        ping_args.wait = runtime::wait::WaitStrategy::Event;
        let ping = run_pair(&ping_args, cores.as_pair(), exe, dir, "ipc")?;
        if let Some(n) = block.stack.held {
            held = Some(held.unwrap_or(0) + n);
        }
        if round == 0 {
            rt.extend(block.stack.rt);
            rt.extend(bare.1);
            rt.extend(ping.1);
        }
        stacks.push(block.stack.run);
        bares.push(bare.0);
        pings.push(ping.0);
    }
    let window = STATS_WINDOW;
    let each = |runs: &[FriRun]| -> Vec<bench::fri::FriLoopStats> {
        runs.iter()
            .map(|r| analyse(std::slice::from_ref(r), window))
            .collect()
    };
    let (stack_runs, bare_runs) = (each(&stacks), each(&bares));
    let ping_runs: Vec<_> = pings.iter().map(|r| bench::analysis::analyse(r)).collect();
    let per_10k = |count: u64, of: u64| {
        if of == 0 {
            0.0
        } else {
            count as f64 * 1e4 / of as f64
        }
    };
    let spread = vec![
        RunSpread::new(
            "stack KRC round trip p50 (µs)",
            stack_runs.iter().map(|s| s.round_trip.p50_us).collect(),
        ),
        RunSpread::new(
            "stack KRC round trip p99 (µs)",
            stack_runs.iter().map(|s| s.round_trip.p99_us).collect(),
        ),
        RunSpread::new(
            "bare remote KRC round trip p50 (µs)",
            bare_runs.iter().map(|s| s.round_trip.p50_us).collect(),
        ),
        RunSpread::new(
            "bare remote KRC round trip p99 (µs)",
            bare_runs.iter().map(|s| s.round_trip.p99_us).collect(),
        ),
        RunSpread::new(
            "stack KRC misses per 10k",
            stack_runs
                .iter()
                .map(|s| per_10k(s.missed, s.cycles))
                .collect(),
        ),
        RunSpread::new(
            "stack late commands per 10k",
            stack_runs
                .iter()
                .map(|s| per_10k(s.late_commands, s.commanded_states))
                .collect(),
        ),
        RunSpread::new(
            "ping-pong late answers per 10k",
            ping_runs
                .iter()
                .map(|s| per_10k(s.deadline_misses, s.cycles))
                .collect(),
        ),
    ];
    let mut report = FriBenchReport::new(
        FriBenchConfig {
            cycles: per_run * args.runs,
            runs: args.runs,
            cycle_ms: 1,
            core_map: cores.to_string(),
            quality_thresholds: if args.strict_quality {
                "strict"
            } else {
                "lenient"
            }
            .to_string(),
            command: args.command_line(&cores.to_string()),
        },
        rt,
        (
            analyse(&stacks, window),
            analyse(&bares, window),
            bench::analysis::analyse_runs(&pings),
        ),
        spread,
        notes,
    );
    report.driver_held = held;
    Ok(report)
}

/// A stack block and the spec its emulator ran with (the bare remote's block reuses it).
struct StackRound {
    stack: StackBlock,
    spec: StackSpec,
}

/// The KRC emulator of a block: the stack's scene as its physics, `cycles` measurements,
/// its timing log at `timing`.
fn krc_args(
    args: &BenchArgs,
    spec: &StackSpec,
    port: u16,
    cpu: Option<usize>,
    timing: &Path,
) -> Result<krc_emulator::sim::KrcSimArgs> {
    let mut krc = children::krc_sim(spec, port)?;
    krc.cycles = Some(args.cycles_per_run());
    krc.timing = Some(timing.to_path_buf());
    krc.cpu = cpu;
    krc.lenient_quality = !args.strict_quality;
    Ok(krc)
}

/// One block of the real FRI stack: driver, emulator, controller; the task's actions driven
/// as `supervisor run` drives them, until the emulator has sent its cycles.
fn run_stack(
    args: &BenchArgs,
    task: &ResolvedTask,
    cores: FriCores,
    exe: &Path,
    dir: &Path,
    round: u64,
    notes: &mut Vec<String>,
) -> Result<StackRound> {
    let instance = fresh_instance();
    crate::run::remove_dead_nodes();
    let robot = shared_types::robot::RobotFile::default();
    let mut stack = Stack::open(task, &robot, &instance, dir, ClockMode::Realtime)?;
    let spec = stack.spec().clone();
    let port = free_udp_port()?;
    let krc_timing = dir.join(format!("fri-krc-{round}.csv"));
    let driver_timing = dir.join(format!("fri-driver-{round}.csv"));
    let driver_rt = dir.join("fri-driver.rt");
    let controller_rt = dir.join("fri-controller.rt");
    let mut driver = children::fri_driver(&spec, None, port)?;
    driver.service.cpu = cores.driver;
    driver.service.rt_report = Some(driver_rt.clone());
    driver.timing = Some(driver_timing.clone());
    driver.timing_cycles = usize::try_from(args.cycles_per_run() + DRIVER_LOG_MARGIN)
        .context("--cycles is too large")?;
    let placed = children::realtime_placements(&cores.as_pair(), &PlantChoice::Fri(None));
    let mut controller = children::controller(&spec, placed.controller);
    controller.service.rt_report = Some(controller_rt.clone());
    // As `supervisor run` launches them: the driver binds its port before the emulator sends.
    stack.launch(exe, &driver)?;
    stack.launch(exe, &krc_args(args, &spec, port, cores.krc, &krc_timing)?)?;
    stack.launch(exe, &controller)?;
    let failed = drive_stack(&mut stack, args.cycles_per_run(), "krc-sim")?;
    if let Some(index) = failed {
        notes.push(format!(
            "run {}: the task's action {} failed (the loop went on holding still)",
            round + 1,
            index + 1
        ));
    }
    // The driver writes its log as it stops, once the emulator has gone silent.
    stack.services.stop_all(Duration::from_secs(3));
    // The driver's last state carries its gate's count; a read error only loses it.
    let _ = stack.watch.poll();
    let held = stack.watch.last_state.map(|state| state.commands_missed);
    let run = FriRun {
        krc: fri_timing::read::<KrcCycle>(&krc_timing)?,
        remote: fri_timing::read::<RemoteCycle>(&driver_timing)?,
    };
    Ok(StackRound {
        stack: StackBlock {
            run,
            rt: vec![
                rt_of("FRI stack driver", &driver_rt),
                rt_of("FRI stack controller", &controller_rt),
                krc_measures(cores.krc),
            ],
            held,
        },
        spec,
    })
}

/// The emulator does not report its measures; these are what it was started with.
fn krc_measures(cpu: Option<usize>) -> RtInForce {
    RtInForce {
        process: "krc-sim (as asked)".into(),
        measures: format!(
            "cpu {}, mlockall, SCHED_FIFO {}, idle states left alone",
            cpu.map_or("any".to_string(), |c| c.to_string()),
            runtime::rt::KRC_PRIORITY
        ),
    }
}

/// One block of the bare FRI remote, on the driver's CPU with the driver's settings,
/// answering the same emulator.
fn run_bare_remote(
    args: &BenchArgs,
    spec: &StackSpec,
    cores: FriCores,
    exe: &Path,
    dir: &Path,
    round: u64,
) -> Result<(FriRun, Vec<RtInForce>)> {
    let port = free_udp_port()?;
    let krc_timing = dir.join(format!("bare-krc-{round}.csv"));
    let remote_timing = dir.join(format!("bare-remote-{round}.csv"));
    let rt = dir.join("fri-remote.rt");
    let mut services = Services::default();
    let role = ("fri-remote", PLANT_PRIORITY, cores.driver);
    launch_peer(&mut services, exe, &fresh_instance(), role, |peer| {
        peer.ports = Some(port.to_string());
        peer.cycles = args.cycles_per_run() + DRIVER_LOG_MARGIN;
        peer.timing = Some(remote_timing.clone());
        peer.rt_report = Some(rt.clone());
    })?;
    let mut krc = krc_args(args, spec, port, cores.krc, &krc_timing)?;
    // No supervisor watches this block: no ground truth to publish.
    krc.instance = None;
    services.launch(exe, &krc)?;
    let limit = crate::bench::STARTUP * 2 + PERIOD * args.cycles_per_run() as u32 * 2;
    await_peers(&mut services, 2, limit)?;
    let run = FriRun {
        krc: fri_timing::read::<KrcCycle>(&krc_timing)?,
        remote: fri_timing::read::<RemoteCycle>(&remote_timing)?,
    };
    if run.krc.is_empty() {
        bail!("the emulator of the bare FRI remote's block sent nothing");
    }
    Ok((run, vec![rt_of("bare FRI remote", &rt)]))
}

/// The bare remote peer's loop: bind the port, answer until the KRC falls silent.
pub(crate) fn remote_peer(port: u16, capacity: u64, timing: &Path) -> Result<()> {
    use fri_driver::driver::link::{Link, Wait};
    let localhost = std::net::IpAddr::V4(std::net::Ipv4Addr::LOCALHOST);
    // The driver's own socket and wait, as `supervisor run --plant fri` starts it.
    let mut link = Link::bind(
        std::net::SocketAddr::new(localhost, port),
        Wait::Block,
        localhost,
    )?;
    let capacity = usize::try_from(capacity).context("--cycles is too large")?;
    let log =
        bench::fri_remote::bare_remote(&mut link, capacity, crate::bench::STARTUP, REMOTE_SILENCE)?;
    log.write(timing)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fri_core_maps_parse_and_are_checked() {
        let two = [0, 1];
        let cores = FriCores::parse("krc=0,driver=1,controller=1", &two).unwrap();
        assert_eq!(
            (cores.krc, cores.driver, cores.controller),
            (Some(0), Some(1), Some(1))
        );
        assert_eq!(cores.to_string(), "krc=0,driver=1,controller=1");
        assert_eq!(
            FriCores::parse(&FriCores::default_for(&two).to_string(), &two),
            Ok(FriCores::default_for(&two))
        );
        assert_eq!(FriCores::parse("none", &two).unwrap().driver, None);
        assert!(FriCores::parse("driver=9", &two)
            .unwrap_err()
            .contains("CPU 9"));
        assert!(FriCores::parse("plant=0", &two)
            .unwrap_err()
            .contains("unknown role"));
        assert!(FriCores::parse("split", &two)
            .unwrap_err()
            .contains("bad FRI core map"));
        assert!(FriCores::parse("krc=x", &two)
            .unwrap_err()
            .contains("bad CPU"));
        let one = FriCores::default_for(&[3]);
        assert_eq!((one.krc, one.controller), (Some(3), Some(3)));
    }
}
