//! The command line every service process accepts, and the start-up steps they share.

use std::path::PathBuf;

use anyhow::{bail, Result};
use shared_types::schema::{load_task_file, ResolvedTask};

use crate::clock::ClockMode;
use crate::rt::{RtReport, RtRequest};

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
        },
    );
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
