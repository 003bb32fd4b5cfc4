//! Records every topic of a stack instance to MCAP, and reads recordings back.
//!
//! The recorder is a process of its own that only subscribes: it cannot slow the 1 kHz loop.
//! Each topic becomes one MCAP channel with JSON messages and a JSON Schema, so Foxglove shows
//! every field by name, and a 3D view in Foxglove's well-known schemas (scene and frames)
//! shows the table, the objects, the tool, the goal and the measured force. Topic names are
//! stable (`/pushstack/...`), log times wall-clock, the task is attached. The same channels can
//! be served live over Foxglove's WebSocket protocol (`--foxglove`). [`read_run`] loads a
//! recording into the stack's message types, [`export_csv`] writes one CSV file per topic.

mod channel;
mod clock;
mod csv;
#[cfg(test)]
mod every_form;
mod json;
mod live;
mod out;
mod ports;
mod priority;
mod python;
mod read;
mod record;
mod scene;
mod schema;
mod sink;
mod target;
mod writer;

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use runtime::ipc::Liveness;

pub use channel::Channel;
pub use csv::{csv_path, csv_paths, export_csv};
pub use out::{declarations, Declaration, Out, TOPIC_PREFIX};
pub use python::python_layouts;
pub use read::{read_run, recorded_state_count, Run};
pub use record::{record, record_with, Recording, READY_ROLE, ROLE};
pub use scene::{object_frame, TCP_FRAME, VIEW_PERIOD_NS, WORLD_FRAME};
pub use schema::{schema, MESSAGE_ENCODING, SCHEMA_ENCODING};
pub use sink::{RecordingStats, METADATA_NAME, TASK_ATTACHMENT};
pub use target::{check_recording_path, recording_stem, LIBRARY};

/// Command line of the recorder process.
#[derive(Debug, Clone, clap::Parser)]
#[command(
    name = "recorder",
    about = "Records every topic of a push stack instance to MCAP"
)]
pub struct RecorderArgs {
    /// Instance name: the topics under `pushstack/<instance>/` are recorded.
    #[arg(long)]
    pub instance: String,
    /// The MCAP file to write (replaced if it exists).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// The task of the run (TOML, scene inline): attached to the recording, and the scene of
    /// the 3D view.
    #[arg(long)]
    pub task: Option<PathBuf>,
    /// Serve the run live to Foxglove's WebSocket protocol on this address (port 0: any).
    #[arg(long)]
    pub foxglove: Option<std::net::SocketAddr>,
    /// Stop when this process (the supervisor) is gone.
    #[arg(long)]
    pub parent_pid: Option<i32>,
    /// Pin the process to this CPU (keep it off the CPU of a lockstep stack).
    #[arg(long)]
    pub cpu: Option<usize>,
}

impl RecorderArgs {
    /// The command line these arguments are parsed from.
    pub fn to_args(&self) -> Vec<String> {
        runtime::service::CommandLine::default()
            .value("instance", &self.instance)
            .option("out", self.out.as_ref().map(|p| p.display()))
            .option("task", self.task.as_ref().map(|p| p.display()))
            .option("foxglove", self.foxglove)
            .option("parent-pid", self.parent_pid)
            .option("cpu", self.cpu)
            .into_args()
    }
}

/// The recorder process: record until SIGINT/SIGTERM or the plant's last state.
pub fn main_with(args: RecorderArgs) -> Result<()> {
    runtime::service::start_off_path(ROLE, args.parent_pid, args.cpu)?;
    if let Some(delay) = injected_start_delay()? {
        tracing::warn!("delaying the start by {delay:?} ({START_DELAY_VAR} is set)");
        std::thread::sleep(delay);
    }
    let recording = Recording {
        instance: args.instance.clone(),
        out: args.out.clone(),
        task: args.task.clone(),
        live: args.foxglove,
    };
    let stats = record_with(&recording, runtime::signals::stop_requested)?;
    tracing::info!(
        path = ?stats.path,
        states = stats.count(Channel::RobotState),
        commands = stats.count(Channel::TwistCommand),
        "recorded"
    );
    Ok(())
}

/// Fault injection for the supervisor's start-up tests and the soak: a recorder started with
/// this variable set to a number of milliseconds waits that long before it opens anything, as
/// a recorder on a slow disk or a loaded machine would.
pub const START_DELAY_VAR: &str = "PUSHSTACK_RECORDER_START_DELAY_MS";

fn injected_start_delay() -> Result<Option<Duration>> {
    let Some(text) = std::env::var_os(START_DELAY_VAR) else {
        return Ok(None);
    };
    let text = text.to_string_lossy();
    match text.trim().parse::<u64>() {
        Ok(ms) => Ok(Some(Duration::from_millis(ms))),
        Err(_) => bail!("{START_DELAY_VAR}=`{text}` is not a number of milliseconds"),
    }
}

/// Wait until the recorder of `instance` has opened every subscription, so that a plant
/// started now loses no cycle to it. Returns false if `timeout` passed first.
pub fn wait_until_ready(instance: &str, timeout: Duration) -> Result<bool> {
    let started = Instant::now();
    loop {
        if runtime::ipc::liveness(READY_ROLE, instance)? == Liveness::Alive {
            return Ok(true);
        }
        if started.elapsed() >= timeout {
            return Ok(false);
        }
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[test]
    fn recorder_arguments_survive_their_command_line() {
        let sample = RecorderArgs::parse_from([
            "recorder",
            "--instance=i",
            "--out=/tmp/run.mcap",
            "--task=/tmp/task.toml",
            "--foxglove=127.0.0.1:8765",
            "--parent-pid=9",
            "--cpu=1",
        ]);
        runtime::service::check_round_trip(&[sample], RecorderArgs::to_args).unwrap();
    }
}
