//! The command line every service process accepts, and the start-up steps they share.

use std::collections::BTreeSet;
use std::fmt::{Debug, Display};
use std::path::{Path, PathBuf};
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
    /// The arguments for `instance`, `task` and `clock`, every other one at its default.
    pub fn new(instance: &str, task: &Path, clock: ClockMode) -> Self {
        Self {
            instance: instance.to_string(),
            task: task.to_path_buf(),
            clock,
            parent_pid: None,
            cpu: None,
            rt_priority: 0,
            wait_strategy: WaitSettings::default().strategy,
            spin_us: crate::wait::DEFAULT_SPIN_US,
            poll_offset_us: crate::wait::DEFAULT_POLL_OFFSET_US,
            keep_idle_states: false,
            rt_report: None,
        }
    }

    /// The command line these arguments are parsed from.
    pub fn to_args(&self) -> Vec<String> {
        CommandLine::default()
            .value("instance", &self.instance)
            .value("task", self.task.display())
            .value("clock", self.clock.name())
            .option("parent-pid", self.parent_pid)
            .option("cpu", self.cpu)
            .value("rt-priority", self.rt_priority)
            .value("wait-strategy", self.wait_strategy)
            .value("spin-us", self.spin_us)
            .value("poll-offset-us", self.poll_offset_us)
            .flag("keep-idle-states", self.keep_idle_states)
            .option("rt-report", self.rt_report.as_ref().map(|p| p.display()))
            .into_args()
    }

    /// The wait settings these arguments give.
    pub fn wait_settings(&self) -> WaitSettings {
        WaitSettings {
            strategy: self.wait_strategy,
            spin: Duration::from_micros(self.spin_us),
            poll_offset: Duration::from_micros(self.poll_offset_us),
        }
    }
}

/// A process's command line written from the argument struct it parses (the `to_args` of each
/// process's arguments), so that the launcher and the process cannot disagree on a flag. Every
/// flag is written `--name=value`: no value is taken for a flag, whatever its first character.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CommandLine(Vec<String>);

impl CommandLine {
    /// `--name=value`.
    pub fn value(mut self, name: &str, value: impl Display) -> Self {
        self.0.push(format!("--{name}={value}"));
        self
    }

    /// `--name=value` when there is a value; nothing (the default) otherwise.
    pub fn option(self, name: &str, value: Option<impl Display>) -> Self {
        match value {
            Some(value) => self.value(name, value),
            None => self,
        }
    }

    /// `--name` when set; nothing otherwise.
    pub fn flag(mut self, name: &str, set: bool) -> Self {
        if set {
            self.0.push(format!("--{name}"));
        }
        self
    }

    /// `--name=value` for a `clap::ValueEnum`, by the name clap parses. (A variant clap skips
    /// has no name and is left out: the round-trip check of the struct then fails.)
    pub fn choice(self, name: &str, value: impl clap::ValueEnum) -> Self {
        match value.to_possible_value() {
            Some(possible) => self.value(name, possible.get_name()),
            None => self,
        }
    }

    /// The arguments of a flattened struct.
    pub fn with(mut self, args: Vec<String>) -> Self {
        self.0.extend(args);
        self
    }

    /// The arguments, without the program name.
    pub fn into_args(self) -> Vec<String> {
        self.0
    }
}

/// Checks a `to_args` against the parser it writes for: every sample parses back to itself
/// (compared through `Debug`, which shows every field and floats exactly), and every flag of
/// `P` is written for at least one sample, so that a flag added later and left out of
/// `to_args` fails the check. Give samples whose values differ from the defaults.
pub fn check_round_trip<P>(samples: &[P], to_args: impl Fn(&P) -> Vec<String>) -> Result<(), String>
where
    P: clap::Parser + Debug,
{
    let command = P::command();
    let mut unwritten: BTreeSet<String> = command
        .get_arguments()
        .filter_map(|arg| arg.get_long())
        .filter(|long| !matches!(*long, "help" | "version"))
        .map(String::from)
        .collect();
    for sample in samples {
        let args = to_args(sample);
        let line = std::iter::once(command.get_name().to_string()).chain(args.iter().cloned());
        let parsed =
            P::try_parse_from(line).map_err(|e| format!("{args:?} does not parse: {e}"))?;
        let (parsed, sample) = (format!("{parsed:?}"), format!("{sample:?}"));
        if parsed != sample {
            return Err(format!(
                "{args:?} parses to\n{parsed}\ninstead of\n{sample}"
            ));
        }
        for arg in &args {
            if let Some(flag) = arg.strip_prefix("--") {
                unwritten.remove(flag.split('=').next().unwrap_or(flag));
            }
        }
    }
    match unwritten.is_empty() {
        true => Ok(()),
        false => Err(format!("flags no sample writes: {unwritten:?}")),
    }
}

/// Every service flag with a value other than its default: the service part of the samples
/// that the processes' round-trip tests ([`check_round_trip`]) give.
pub const EVERY_SERVICE_FLAG: [&str; 11] = [
    "--instance=-odd name",
    "--task=/tmp/a task.toml",
    "--clock=realtime",
    "--parent-pid=42",
    "--cpu=3",
    "--rt-priority=71",
    "--wait-strategy=spin-event",
    "--spin-us=17",
    "--poll-offset-us=230",
    "--keep-idle-states",
    "--rt-report=/tmp/rt.txt",
];

/// A service after its common start-up.
pub struct Started {
    /// The task it serves.
    pub task: ResolvedTask,
    /// Which real-time measures are in force.
    pub rt: RtReport,
}

/// What every process of a stack does first: logging, signals, and the watch on the process
/// that launched it (it ends with its parent).
fn init(role: &str, parent_pid: Option<i32>) -> Result<()> {
    crate::logging::init(role);
    crate::signals::install();
    if let Some(parent) = parent_pid {
        if !crate::signals::die_with_parent(parent) {
            bail!("{role}: the launching process {parent} is already gone");
        }
    }
    Ok(())
}

/// Start-up of a process off the real-time path (the recorder, the ROS 2 bridge): the common
/// part, then pinned to `cpu` if given, at no real-time priority.
pub fn start_off_path(role: &str, parent_pid: Option<i32>, cpu: Option<usize>) -> Result<()> {
    init(role, parent_pid)?;
    if cpu.is_some() {
        let request = RtRequest {
            fifo_priority: None,
            cpu,
            lock_memory: false,
            hold_dma_latency: false,
        };
        crate::rt::apply(role, &request);
    }
    Ok(())
}

/// Common start-up: logging, signals, parent watch, real-time setup, task loading.
pub fn start(role: &str, args: &ServiceArgs) -> Result<Started> {
    init(role, args.parent_pid)?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    /// The service arguments as a process of their own parses them.
    #[derive(Debug, Parser)]
    struct Service {
        #[command(flatten)]
        args: ServiceArgs,
    }

    fn parse(line: &[&str]) -> Service {
        Service::try_parse_from(std::iter::once("service").chain(line.iter().copied()))
            .unwrap_or_else(|e| panic!("{line:?}: {e}"))
    }

    #[test]
    fn service_arguments_survive_their_command_line() {
        let every_flag = parse(&EVERY_SERVICE_FLAG);
        let fewest = parse(&["--instance=i", "--task=t.toml"]);
        check_round_trip(&[every_flag, fewest], |s| s.args.to_args()).unwrap();
    }

    #[test]
    fn new_gives_the_parser_s_defaults() {
        let parsed = parse(&["--instance=i", "--task=t.toml", "--clock=realtime"]).args;
        let built = ServiceArgs::new("i", Path::new("t.toml"), ClockMode::Realtime);
        assert_eq!(format!("{built:?}"), format!("{parsed:?}"));
    }

    #[test]
    fn a_flag_left_out_fails_the_check() {
        let sample = parse(&["--instance=i", "--task=t.toml", "--cpu=3"]);
        let without_cpu = |s: &Service| {
            let mut args = s.args.to_args();
            args.retain(|a| !a.starts_with("--cpu"));
            args
        };
        assert!(check_round_trip(&[sample], without_cpu).is_err());
        let default_cpu = parse(&["--instance=i", "--task=t.toml"]);
        let error = check_round_trip(&[default_cpu], without_cpu).unwrap_err();
        assert!(error.contains("cpu"), "{error}");
    }

    #[test]
    fn command_lines_write_values_that_look_like_flags() {
        let line = CommandLine::default()
            .value("x", -1.5)
            .option("y", None::<u8>)
            .option("z", Some("a b"))
            .flag("f", true)
            .flag("g", false)
            .choice("c", ClockChoice::Lock)
            .into_args();
        assert_eq!(line, ["--x=-1.5", "--z=a b", "--f", "--c=lock"]);
    }

    #[derive(Debug, Clone, Copy, clap::ValueEnum)]
    enum ClockChoice {
        Lock,
    }
}
