//! The supervisor of the push stack: the command line, launching the services, the action
//! state machine with its end conditions confirmed, health watching, and the summary.
//!
//! Its parts: [`sequencer`] (the action state machine, pure), [`children`] (each child's
//! command line from the argument struct it parses), [`launch`] (child processes),
//! [`stack`] (one stack under supervision: task file, ports, services, sequence),
//! [`health`] (faults), [`summary`] (the judgement of a run), [`terminal`] (progress), and the
//! commands built from them: [`run`], [`bench`], [`reproduce`] and [`sweep`] (many lockstep
//! runs at once through [`pool`]); and the bring-up tools for a
//! real robot: [`krc_check`] (the FRI link in monitor mode) and [`dry_run`] (command mode
//! holding a zero twist).

pub mod bench;
pub mod bench_fri;
pub mod children;
pub mod claim;
pub mod dry_run;
pub mod health;
pub mod krc_check;
pub mod launch;
pub mod perturb;
pub mod pool;
pub mod reproduce;
pub mod robot;
pub mod run;
pub mod sequencer;
pub mod soak;
pub mod stack;
pub mod summary;
pub mod sweep;
pub mod terminal;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use runtime::ClockMode;
use shared_types::schema::{default_task, load_task_file};

/// Where `--foxglove` alone serves the live view: loopback only, Foxglove's usual port.
pub const DEFAULT_FOXGLOVE_ADDRESS: &str = "127.0.0.1:8765";

/// Exit code of a task that ran but failed (goal missed, action failed, fault).
pub const EXIT_TASK_FAILED: u8 = 1;
/// Exit code of bad input (unreadable or invalid task file, bad arguments).
pub const EXIT_BAD_INPUT: u8 = 2;
/// Exit code when the stack could not be brought up.
pub const EXIT_STARTUP: u8 = 3;

/// Command line of the supervisor.
#[derive(Debug, Parser)]
#[command(
    name = "supervisor",
    version,
    about = "Force-guided pushing with a KUKA LWR 4+: runs push tasks on the simulated plant"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a push task (the built-in default task when no file is given).
    Run {
        /// Task file (TOML). Without it, the default task runs: a line pusher moves a 2 kg
        /// block 0.3 m, starting 4 cm off-centre.
        task: Option<PathBuf>,
        /// `lockstep` (deterministic, as fast as possible) or `realtime` (1 kHz wall clock).
        /// Default: lockstep on the simulated plant, realtime on the FRI plant.
        #[arg(long)]
        clock: Option<ClockMode>,
        /// Instance name for the topics (default: a fresh one).
        #[arg(long)]
        instance: Option<String>,
        /// Write the plant's per-cycle trace (CSV) here (simulated plant only).
        #[arg(long)]
        trace: Option<PathBuf>,
        /// `sim` (Rapier physics) or `fri` (the FRI driver: a KUKA LWR 4+ at `--krc`, or the
        /// KRC emulator with the simulated physics when no address is given). The FRI link
        /// runs on the wall clock.
        #[arg(long, default_value = "sim", value_parser = ["sim", "fri"])]
        plant: String,
        /// Address of the robot controller (KRC) for `--plant fri`, e.g. 192.168.0.20:49938
        /// (overrides the robot file's `[krc]`).
        #[arg(long)]
        krc: Option<std::net::SocketAddr>,
        /// The lab's robot file (TOML): KRC address, control mode, tool, base, impedance and
        /// the protective limits every plant enforces. Overrides the task's `robot_file`;
        /// without either, the emulated robot's defaults apply.
        #[arg(long)]
        robot: Option<PathBuf>,
        /// FRI control mode, `cartesian` or `joint` (overrides the robot file).
        #[arg(long, value_parser = robot::parse_mode)]
        mode: Option<shared_types::robot::ControlMode>,
        /// Source of tau_z on the FRI plant, `joint7` or `tcp` (overrides the robot file).
        #[arg(long, value_parser = robot::parse_tau_z_source)]
        tau_z_source: Option<shared_types::robot::TauZSource>,
        /// TCP position in the flange frame, m: X,Y,Z (overrides the robot file).
        #[arg(long, value_parser = robot::parse_tool_offset, allow_hyphen_values = true)]
        tool_offset: Option<[f64; 3]>,
        /// Write the summary as JSON here.
        #[arg(long)]
        summary: Option<PathBuf>,
        /// Lockstep: run both services on this CPU (default: picked per instance).
        #[arg(long)]
        cpu: Option<usize>,
        /// Record every topic to an MCAP file (alone: run-<instance>.mcap here). Only a new
        /// file or an earlier recording of this stack is written; anything else is refused.
        #[arg(long, num_args = 0..=1)]
        record: Option<Option<PathBuf>>,
        /// Serve the run live to Foxglove over its WebSocket protocol on ADDR (alone:
        /// 127.0.0.1:8765); open it in Foxglove with "Open connection", Foxglove WebSocket.
        #[arg(long, value_name = "ADDR", num_args = 0..=1,
              default_missing_value = DEFAULT_FOXGLOVE_ADDRESS)]
        foxglove: Option<std::net::SocketAddr>,
        /// Publish the run to ROS 2 over DDS (the robot file's `[ros2]` section sets the
        /// namespace, domain, rate and interface), and hear a stop from ROS 2.
        #[arg(long)]
        ros2: bool,
        /// Print only the summary.
        #[arg(long)]
        quiet: bool,
        /// Print only the summary, as JSON (implies --quiet).
        #[arg(long)]
        json: bool,
        /// Bound of each start-up step, s: the recorder coming up, the plant's first state
        /// after its launch, the controller's first command after that state.
        #[arg(long, default_value_t = health::DEFAULT_START_STEP.as_secs_f64(), value_parser = parse_seconds)]
        start_timeout: f64,
        /// With `--plant fri`: enter command mode through the normal handshake, command a zero
        /// twist, leave command mode, and report the drift of the commanded and the measured
        /// frame and the link quality. None of the task's actions runs.
        #[arg(long)]
        dry_run: bool,
        /// How long the dry run commands the zero twist, s.
        #[arg(long, default_value_t = dry_run::DEFAULT_SECONDS, value_parser = parse_seconds, requires = "dry_run")]
        dry_run_seconds: f64,
    },
    /// Check the FRI link to a KUKA controller in monitor mode (never commanding): whether
    /// measurements arrive, the link's quality and timing, the joints against their limits,
    /// the drives, the KRL handshake state, and what to fix.
    KrcCheck(krc_check::KrcCheckArgs),
    /// Draw the figures of a recorded run (PNG): commanded velocities and measured wrench by
    /// phase, and a top view of the paths.
    Plot {
        /// The MCAP recording.
        run: PathBuf,
        /// Where to write the figures (default: next to the recording).
        #[arg(long)]
        out: Option<PathBuf>,
        /// The task of the run, to mark the goal in the top view (default: the task the
        /// recording holds).
        #[arg(long)]
        task: Option<PathBuf>,
        /// Replace figures that exist already (they are named after the recording).
        #[arg(long)]
        force: bool,
    },
    /// Export a recorded run as CSV files, one per topic (`<recording>-<topic>.csv`).
    Csv {
        /// The MCAP recording.
        run: PathBuf,
        /// Where to write the files (default: next to the recording).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace files that exist already.
        #[arg(long)]
        force: bool,
    },
    /// Export a recorded run in another tool's format: `--ros2` writes a rosbag2 bag (a
    /// directory: `metadata.yaml` and `<OUT>_0.mcap`, CDR messages, every cycle) that
    /// `ros2 bag play` replays and Foxglove opens.
    #[command(group(clap::ArgGroup::new("format").required(true).args(["ros2"])))]
    Export {
        /// As a rosbag2 bag, the ROS 2 bridge's topics and messages.
        #[arg(long)]
        ros2: bool,
        /// The MCAP recording.
        run: PathBuf,
        /// The bag directory to write (it must not exist, unless `--force`).
        out: PathBuf,
        /// The ROS 2 namespace of the topics and the prefix of the tf frames.
        #[arg(long, default_value = "/pushstack")]
        namespace: String,
        /// Replace the bag's files in an existing OUT.
        #[arg(long)]
        force: bool,
    },
    /// Run every experiment scenario of the paper (lockstep, in parallel) and write the table
    /// of the paper's outcomes next to ours, as Markdown and JSON.
    Reproduce {
        /// Folder of the scenario files.
        #[arg(long, default_value = "scenarios")]
        scenarios: PathBuf,
        /// Where to write reproduce.md and reproduce.json.
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Scenarios run at once (default: one per CPU).
        #[arg(long)]
        jobs: Option<usize>,
        /// Run only the experiments whose id starts with this (repeatable), e.g. `3.3`.
        #[arg(long)]
        only: Vec<String>,
        /// Besides the nominal run, run each scenario this many times perturbed (initial poses
        /// by a few mm and degrees, friction by up to ±10 %, fresh noise seeds) and give its
        /// success rate with a 95 % Wilson interval.
        #[arg(long, default_value_t = 0)]
        runs: usize,
        /// Print the report as JSON (one document) instead of the Markdown table; the files
        /// are written all the same.
        #[arg(long)]
        json: bool,
    },
    /// A robustness sweep: draw seeded samples of a base task's parameters (SWEEP.toml), run
    /// every strategy on every sample in lockstep, in parallel, and report per strategy the
    /// success rate with its 95 % Wilson interval and the failures by class, as Markdown, JSON
    /// and a PNG map of success over two parameters.
    Sweep {
        /// The sweep file (TOML), e.g. sweeps/line-pusher.toml.
        file: PathBuf,
        /// Where to write <sweep>.md, <sweep>.json and <sweep>-map.png.
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Trials run at once (default: one per CPU).
        #[arg(long)]
        jobs: Option<usize>,
        /// Print the report as JSON (one document) instead of the Markdown table.
        #[arg(long)]
        json: bool,
        /// Print no line per trial.
        #[arg(long)]
        quiet: bool,
    },
    /// Print the default task file.
    DefaultTask,
    /// The latency bench: the stack in realtime mode against the bare timer loop, an iceoryx2
    /// ping-pong and the same loop over UDP, as a table and as JSON.
    Bench(bench::BenchArgs),
    /// Pushes back to back on both clocks with random faults (kill -9 of a service or of the
    /// supervisor, SIGSTOP, a slow recorder), checking after each trial that the fault was
    /// named, the robot stopped, nothing was left behind and the next run succeeds.
    Soak(soak::SoakArgs),
    /// (internal) The simulated plant service.
    #[command(hide = true)]
    Plant(sim_plant::PlantArgs),
    /// (internal) The controller service.
    #[command(hide = true)]
    Controller(controller::ControllerArgs),
    /// (internal) The recorder service.
    #[command(hide = true)]
    Recorder(recorder::RecorderArgs),
    /// (internal) The ROS 2 bridge service.
    #[command(hide = true, name = "ros2-bridge")]
    Ros2Bridge(ros2_bridge::BridgeArgs),
    /// (internal) The FRI driver service: the plant on a KUKA LWR 4+.
    #[command(hide = true, name = "fri-driver")]
    FriDriver(fri_driver::driver::DriverArgs),
    /// (internal) The KRC emulator, with the simulated physics.
    #[command(hide = true, name = "krc-sim")]
    KrcSim(krc_emulator::sim::KrcSimArgs),
}

/// A duration in seconds from the command line (a start-up bound, a watch time): positive,
/// finite, at most an hour.
pub(crate) fn parse_seconds(text: &str) -> Result<f64, String> {
    let seconds: f64 = text
        .parse()
        .map_err(|_| format!("`{text}` is not a number of seconds"))?;
    if seconds.is_finite() && seconds > 0.0 && seconds <= 3600.0 {
        Ok(seconds)
    } else {
        Err(format!("{seconds} s is out of range (0, 3600]"))
    }
}

/// The folder of a file (the current one for a bare name).
fn beside(file: &std::path::Path) -> PathBuf {
    match file.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => dir.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// Refuses to replace any of `outputs` that exists, unless `force`.
fn may_write(outputs: &[PathBuf], force: bool) -> anyhow::Result<()> {
    match outputs.iter().find(|path| path.exists()) {
        Some(path) if !force => anyhow::bail!(
            "refusing to replace {} (give --force to replace the outputs of this recording)",
            path.display()
        ),
        _ => Ok(()),
    }
}

fn plot(
    run: &std::path::Path,
    out: Option<PathBuf>,
    task: Option<PathBuf>,
    force: bool,
) -> anyhow::Result<Vec<PathBuf>> {
    let out = out.unwrap_or_else(|| beside(run));
    let stem = recorder::recording_stem(run);
    may_write(&plots::figure_paths(&out, &stem), force)?;
    let recording = recorder::read_run(run)?;
    let options = match (task, &recording.task) {
        (Some(path), _) => plots::PlotOptions::for_task(&load_task_file(&path)?),
        // The recording's own task, as the recorder attached it.
        (None, Some(text)) => {
            let source = PathBuf::from(format!(
                "{} (attached {})",
                run.display(),
                recorder::TASK_ATTACHMENT
            ));
            let task = shared_types::schema::parse_task(text, &source, None)
                .map_err(|e| anyhow::anyhow!("the task attached to the recording: {e}"))?;
            plots::PlotOptions::for_task(&task)
        }
        (None, None) => plots::PlotOptions::default(),
    };
    plots::plot_run_with(&recording, &out, &stem, &options)
}

fn csv(run: &std::path::Path, out: Option<PathBuf>, force: bool) -> anyhow::Result<Vec<PathBuf>> {
    let out = out.unwrap_or_else(|| beside(run));
    let stem = recorder::recording_stem(run);
    may_write(&recorder::csv_paths(&out, &stem), force)?;
    recorder::export_csv(&recorder::read_run(run)?, &out, &stem)
}

fn export_ros2(
    run: &std::path::Path,
    out: &std::path::Path,
    namespace: String,
    force: bool,
) -> anyhow::Result<Vec<PathBuf>> {
    // Refuse before reading a long recording.
    rosbag::check_out(out, force)?;
    let recording = recorder::read_run(run)?;
    let options = rosbag::Options { namespace, force };
    let bag = rosbag::export(&recording, run, out, &options)?;
    Ok(vec![bag.metadata_path, bag.storage_path])
}

/// Print a run's outcome (as text, or as one line of JSON), write it as JSON to `summary` if
/// asked, and give the exit code of its success.
fn print_outcome<R: serde::Serialize + std::fmt::Display>(
    outcome: &R,
    success: bool,
    json: bool,
    summary: Option<PathBuf>,
) -> ExitCode {
    if json {
        println!("{}", serde_json::to_string(outcome).unwrap_or_default());
    } else {
        println!("{outcome}");
    }
    if let Some(path) = summary {
        let text = serde_json::to_string_pretty(outcome).unwrap_or_default();
        if let Err(e) = std::fs::write(&path, text) {
            eprintln!("error: cannot write {}: {e}", path.display());
            return ExitCode::from(EXIT_STARTUP);
        }
    }
    if success {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(EXIT_TASK_FAILED)
    }
}

/// Print the files a command wrote, one per line, or its error.
fn list_files(result: anyhow::Result<Vec<PathBuf>>) -> ExitCode {
    match result {
        Ok(files) => {
            for file in files {
                println!("{}", file.display());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(EXIT_BAD_INPUT)
        }
    }
}

/// Name the files a report command wrote (on stderr with `--json`, where stdout is one JSON
/// document), or its error.
fn report_files(written: anyhow::Result<Vec<PathBuf>>, json: bool) -> ExitCode {
    match written {
        Ok(files) => {
            for file in files {
                if json {
                    eprintln!("wrote {}", file.display());
                } else {
                    println!("wrote {}", file.display());
                }
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(EXIT_BAD_INPUT)
        }
    }
}

/// `supervisor run --plant fri --dry-run`: the report on stdout (as JSON with `--json`, and
/// into `--summary`), exit 0 when it went as it should, 1 when not, 3 when the stack could not
/// be started.
fn dry_run_with(
    task: &shared_types::schema::ResolvedTask,
    options: &run::RunOptions,
    seconds: f64,
    json: bool,
    summary: Option<PathBuf>,
) -> ExitCode {
    let report = match dry_run::dry_run(task, options, seconds) {
        Ok(report) => report,
        Err(e) => {
            eprintln!("error: {e:#}");
            return ExitCode::from(EXIT_STARTUP);
        }
    };
    print_outcome(&report, report.success, json, summary)
}

/// Run the command line.
pub fn main_with(cli: Cli) -> ExitCode {
    match cli.command {
        Command::Plant(args) => runtime::service::exit_code(sim_plant::main_with(args)),
        Command::Controller(args) => runtime::service::exit_code(controller::main_with(args)),
        Command::Recorder(args) => runtime::service::exit_code(recorder::main_with(args)),
        Command::Ros2Bridge(args) => runtime::service::exit_code(ros2_bridge::main_with(args)),
        Command::FriDriver(args) => {
            runtime::service::exit_code(fri_driver::driver::main_with(args))
        }
        Command::KrcSim(args) => runtime::service::exit_code(krc_emulator::sim::main_with(args)),
        Command::Plot {
            run,
            out,
            task,
            force,
        } => list_files(plot(&run, out, task, force)),
        Command::Csv { run, out, force } => list_files(csv(&run, out, force)),
        Command::Export {
            ros2: _,
            run,
            out,
            namespace,
            force,
        } => list_files(export_ros2(&run, &out, namespace, force)),
        Command::Bench(args) => bench::main_with(args),
        Command::KrcCheck(args) => krc_check::main_with(args),
        Command::Soak(args) => soak::main_with(args),
        Command::Reproduce {
            scenarios,
            out,
            jobs,
            only,
            runs,
            json,
        } => {
            runtime::logging::init("supervisor");
            let options = reproduce::ReproduceOptions {
                scenarios,
                out: out.clone(),
                jobs,
                only,
                runs,
                exe: None,
                progress: true,
            };
            let written = reproduce::reproduce(&options).and_then(|report| {
                if json {
                    println!("{}", serde_json::to_string(&report)?);
                } else {
                    print!("{}", report.markdown());
                }
                report.write(&out)
            });
            report_files(written, json)
        }
        Command::Sweep {
            file,
            out,
            jobs,
            json,
            quiet,
        } => {
            runtime::logging::init("supervisor");
            let options = sweep::SweepOptions {
                file: file.clone(),
                jobs,
                exe: None,
                progress: !quiet,
            };
            let stem = file
                .file_stem()
                .map_or_else(|| "sweep".into(), |s| s.to_string_lossy().into_owned());
            let written = sweep::sweep(&options).and_then(|report| {
                if json {
                    println!("{}", serde_json::to_string(&report)?);
                } else {
                    print!("{}", report.markdown());
                }
                report.write(&out, &stem)
            });
            report_files(written, json)
        }
        Command::DefaultTask => {
            print!("{}", shared_types::schema::DEFAULT_TASK_TOML);
            ExitCode::SUCCESS
        }
        Command::Run {
            task,
            clock,
            instance,
            trace,
            summary,
            cpu,
            record,
            foxglove,
            ros2,
            plant,
            krc,
            robot,
            mode,
            tau_z_source,
            tool_offset,
            quiet,
            json,
            start_timeout,
            dry_run,
            dry_run_seconds,
        } => {
            runtime::logging::init("supervisor");
            runtime::signals::install();
            let task = match task {
                Some(path) => match load_task_file(&path) {
                    Ok(task) => task,
                    Err(e) => {
                        eprintln!("error: {e}");
                        return ExitCode::from(EXIT_BAD_INPUT);
                    }
                },
                None => default_task(),
            };
            let flags = robot::RobotFlags {
                file: robot,
                krc,
                mode,
                tau_z_source,
                tool_offset,
            };
            let mut robot = match robot::resolve(&task, &flags) {
                Ok(robot) => robot,
                Err(e) => {
                    eprintln!("error: {e}");
                    return ExitCode::from(EXIT_BAD_INPUT);
                }
            };
            robot.ros2.enabled |= ros2;
            if robot.ros2.start_from_ros2 && !robot.ros2.enabled {
                eprintln!(
                    "error: ros2.start_from_ros2 waits for a start over ROS 2: it needs the bridge (--ros2, or ros2.enabled = true)"
                );
                return ExitCode::from(EXIT_BAD_INPUT);
            }
            let fri = plant == "fri";
            let clock = clock.unwrap_or(if fri {
                ClockMode::Realtime
            } else {
                ClockMode::Lockstep
            });
            let options = run::RunOptions {
                clock,
                instance,
                trace,
                verbosity: if json {
                    terminal::Verbosity::Json
                } else if quiet {
                    terminal::Verbosity::Quiet
                } else {
                    terminal::Verbosity::Normal
                },
                service_exe: None,
                cpu,
                record: None,
                foxglove,
                plant: run::PlantChoice::Sim,
                start_step: std::time::Duration::from_secs_f64(start_timeout),
                robot: robot.clone(),
            };
            let mut options = options;
            if fri {
                if clock == ClockMode::Lockstep {
                    eprintln!("error: the FRI link runs on the wall clock: use --clock realtime with --plant fri");
                    return ExitCode::from(EXIT_BAD_INPUT);
                }
                if options.trace.is_some() {
                    eprintln!(
                        "error: --trace records the simulated plant; use --record with --plant fri"
                    );
                    return ExitCode::from(EXIT_BAD_INPUT);
                }
                options.plant = run::PlantChoice::Fri(robot::krc_address(&robot));
            } else if krc.is_some() {
                eprintln!("error: --krc needs --plant fri");
                return ExitCode::from(EXIT_BAD_INPUT);
            } else if dry_run {
                eprintln!("error: --dry-run checks the FRI link: use it with --plant fri");
                return ExitCode::from(EXIT_BAD_INPUT);
            }
            if let Some(path) = record {
                // `--record` alone: a fresh name, never one that exists already.
                let path = path.unwrap_or_else(|| {
                    let instance = options.instance.get_or_insert_with(launch::fresh_instance);
                    PathBuf::from(format!("run-{instance}.mcap"))
                });
                if let Err(e) = recorder::check_recording_path(&path) {
                    eprintln!("error: --record: {e}");
                    return ExitCode::from(EXIT_BAD_INPUT);
                }
                options.record = Some(path);
            }
            if dry_run {
                return dry_run_with(&task, &options, dry_run_seconds, json, summary);
            }
            match run::run(&task, &options) {
                Ok(result) => print_outcome(&result, result.success, json, summary),
                Err(e) => {
                    eprintln!("error: {e:#}");
                    ExitCode::from(EXIT_STARTUP)
                }
            }
        }
    }
}
