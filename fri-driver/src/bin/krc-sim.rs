//! `krc-sim`: the KRC emulator on loopback UDP, for running a remote against without a
//! robot. Prints mode changes, fallbacks and the link statistics once per second.

use std::net::{IpAddr, Ipv4Addr, SocketAddr};
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;

use clap::Parser;
use fri_driver::codec::InterfaceState;
use fri_driver::krc::udp::{LoopbackRunner, UdpConfig, DEFAULT_REMOTE_PORT};
use fri_driver::krc::{
    quality_name, FaultConfig, KrcConfig, KrcEmulator, MsrDatagram, Schedule, Strategy,
};

/// Emulated KUKA KRC speaking FRI 1.x on loopback UDP.
#[derive(Debug, Parser)]
#[command(name = "krc-sim", version)]
struct Args {
    /// UDP port of the remote (where measurements are sent).
    #[arg(long, default_value_t = DEFAULT_REMOTE_PORT)]
    port: u16,
    /// IP address of the remote; loopback only.
    #[arg(long, default_value_t = IpAddr::V4(Ipv4Addr::LOCALHOST))]
    remote: IpAddr,
    /// Local UDP port to send from; 0 picks a free one.
    #[arg(long, default_value_t = 0)]
    local_port: u16,
    /// FRI cycle time, ms (1..=100).
    #[arg(long, default_value_t = 1)]
    cycle_ms: u32,
    /// Stop after this many cycles; without it, run until interrupted.
    #[arg(long)]
    cycles: Option<u64>,
    /// Initial control strategy: 10 joint position, 20 Cartesian impedance.
    #[arg(long, default_value_t = 10, value_parser = parse_strategy)]
    strategy: i32,
    /// Consecutive cycles at quality OK or better before a start is granted.
    #[arg(long)]
    good_cycles: Option<u32>,
    /// Drop a burst of answers starting at this cycle (with --drop-count).
    #[arg(long, requires = "drop_count")]
    drop_start: Option<u64>,
    /// Length of the dropped burst, cycles.
    #[arg(long, requires = "drop_start")]
    drop_count: Option<u64>,
    /// Drop each answer with this probability instead.
    #[arg(long, conflicts_with = "drop_start")]
    drop_prob: Option<f64>,
    /// Latency added to every answer, ms.
    #[arg(long, default_value_t = 0.0)]
    latency_ms: f64,
    /// Extra random latency per answer, uniform in [0, this), ms.
    #[arg(long, default_value_t = 0.0)]
    jitter_ms: f64,
    /// Seed of the random faults.
    #[arg(long, default_value_t = 1)]
    seed: u64,
}

fn parse_strategy(s: &str) -> Result<i32, String> {
    let n: i32 = s.parse().map_err(|e| format!("{e}"))?;
    Strategy::from_krl_number(n)
        .map(|_| n)
        .ok_or_else(|| format!("strategy {n} is not emulated (10 or 20)"))
}

impl Args {
    fn krc_config(&self) -> KrcConfig {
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
            faults: FaultConfig {
                seed: self.seed,
                drop_answers,
                added_latency_s: self.latency_ms * 1e-3,
                latency_jitter_s: self.jitter_ms * 1e-3,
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
                println!("fallback at {f}");
            }
        }
        if msr.intf.state != self.state {
            self.state = msr.intf.state;
            println!("t = {t:.3} s: interface now {:?}", self.state);
        }
        if emu.cycle().is_multiple_of(self.cycles_per_report) {
            let s = msr.intf.stat;
            println!(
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

fn main() -> ExitCode {
    let args = Args::parse();
    let mut emu = match KrcEmulator::new(args.krc_config()) {
        Ok(emu) => emu,
        Err(e) => {
            eprintln!("krc-sim: invalid configuration: {e}");
            return ExitCode::FAILURE;
        }
    };
    let config = UdpConfig {
        bind: SocketAddr::new(IpAddr::V4(Ipv4Addr::LOCALHOST), args.local_port),
        remote: SocketAddr::new(args.remote, args.port),
        max_cycles: args.cycles,
        ..UdpConfig::default()
    };
    let runner = match LoopbackRunner::bind(config.clone()) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("krc-sim: {e}");
            return ExitCode::FAILURE;
        }
    };
    if let Ok(local) = runner.local_addr() {
        println!(
            "krc-sim: {local} -> {}, cycle {} ms",
            config.remote, args.cycle_ms
        );
    }
    let mut reporter = Reporter {
        state: InterfaceState::Monitor,
        fallbacks: 0,
        cycles_per_report: u64::from(1000 / args.cycle_ms.max(1)).max(1),
    };
    // Nothing sets the flag: a run ends at --cycles or when the process is interrupted.
    let stop = AtomicBool::new(false);
    match runner.run(&mut emu, &stop, |emu, d| reporter.observe(emu, d)) {
        Ok(summary) => {
            println!("krc-sim: {summary:?}, {:?}", emu.counters());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("krc-sim: {e}");
            ExitCode::FAILURE
        }
    }
}
