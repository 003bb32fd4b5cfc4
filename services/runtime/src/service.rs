//! The command line every service process accepts, and the start-up steps they share.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use shared_types::schema::{load_task_file, ResolvedTask};

use crate::clock::ClockMode;
use crate::rt::{RtReport, RtRequest};
use crate::wait::{WaitSettings, WaitStrategy};

/// Arguments common to the plant and the controller. The supervisor passes them when it
/// launches a service; a user starting one by hand passes the same.
#[derive(Debug, Clone, clap::Args)]
pub struct ServiceArgs {
    /// Instance name: every topic lives under `pushstack/<instance>/`.
    #[arg(long)]
    pub instance: String,
    /// The task file (scene, limits, actions).
    #[arg(long)]
    pub task: PathBuf,
    /// `lockstep` (deterministic, as fast as possible) or `realtime` (wall-clock cycle).
    #[arg(long, default_value = "lockstep")]
    pub clock: ClockMode,
    /// Stop when this process (the supervisor) is gone.
    #[arg(long)]
    pub parent_pid: Option<i32>,
    /// Pin the process to this CPU.
    #[arg(long)]
    pub cpu: Option<usize>,
    /// SCHED_FIFO priority in realtime mode (0: stay SCHED_OTHER).
    #[arg(long, default_value_t = 0)]
    pub rt_priority: i32,
    /// Realtime: how the process waits for the message of each cycle: `event`, `spin`,
    /// `spin-event` or `poll` (lockstep always waits on events). The FRI driver waits on its
    /// socket by its own `--wait`.
    #[arg(long, default_value_t = WaitSettings::default().strategy)]
    pub wait_strategy: WaitStrategy,
    /// `spin-event`: length of the busy-poll window, µs.
    #[arg(long, default_value_t = crate::wait::DEFAULT_SPIN_US)]
    pub spin_us: u64,
    /// `poll`: when the controller reads the state, µs after the plant's tick.
    #[arg(long, default_value_t = crate::wait::DEFAULT_POLL_OFFSET_US)]
    pub poll_offset_us: u64,
    /// Realtime: do not hold `/dev/cpu_dma_latency` at 0. On a VM that also runs the KRC
    /// emulator, holding it made the FRI link miss answers (`supervisor run` passes this then).
    #[arg(long)]
    pub keep_idle_states: bool,
    /// Write which real-time measures are in force to this file at start (for the bench).
    #[arg(long)]
    pub rt_report: Option<PathBuf>,
}

impl ServiceArgs {
    /// The wait settings these arguments give.
    pub fn wait_settings(&self) -> WaitSettings {
        WaitSettings {
            strategy: self.wait_strategy,
            spin: Duration::from_micros(self.spin_us),
            poll_offset: Duration::from_micros(self.poll_offset_us),
        }
    }
}

/// A service after its common start-up.
pub struct Started {
    /// The task it serves.
    pub task: ResolvedTask,
    /// Which real-time measures are in force.
    pub rt: RtReport,
}

/// Common start-up: logging, signals, parent watch, real-time setup, task loading.
pub fn start(role: &str, args: &ServiceArgs) -> Result<Started> {
    crate::logging::init(role);
    crate::signals::install();
    if let Some(parent) = args.parent_pid {
        if !crate::signals::die_with_parent(parent) {
            bail!("{role}: the launching process {parent} is already gone");
        }
    }
    let task = load_task_file(&args.task)?;
    let realtime = args.clock == ClockMode::Realtime;
    let rt = crate::rt::apply(
        role,
        &RtRequest {
            fifo_priority: (realtime && args.rt_priority > 0).then_some(args.rt_priority),
            cpu: args.cpu,
            lock_memory: realtime,
            hold_dma_latency: !args.keep_idle_states,
        },
    );
    if let Some(path) = &args.rt_report {
        std::fs::write(path, rt.to_string())
            .with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(Started { task, rt })
}

/// Turn a service's result into its exit code, printing the error chain on failure.
pub fn exit_code(result: Result<()>) -> std::process::ExitCode {
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            tracing::error!("{e:#}");
            eprintln!("error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
