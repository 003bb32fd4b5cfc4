//! `supervisor run`: launch the stack for one task, drive the action sequence, watch health,
//! and end with a summary. Every exit path stops the robot and reaps the services.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use runtime::rt::CoreMap;
use runtime::{signals, ClockMode};
use shared_types::robot::RobotFile;
use shared_types::schema::ResolvedTask;
use shared_types::{ActionStatus, RequestKind, UnknownCode};

use crate::children;
use crate::claim::claim_instance;
use crate::health::Fault;
use crate::launch::{fresh_instance, own_executable};
use crate::sequencer::{Sequencer, Step, Then, Verdict};
use crate::stack::Stack;
use crate::summary::{judge, RunRecord, Summary};
use crate::terminal::{Reporter, Verbosity};

/// Options of one run.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Clock mode.
    pub clock: ClockMode,
    /// Instance name (default: fresh).
    pub instance: Option<String>,
    /// Plant trace (CSV) path.
    pub trace: Option<PathBuf>,
    /// What to print while running.
    pub verbosity: Verbosity,
    /// The executable providing the `plant` and `controller` services (default: this one).
    pub service_exe: Option<PathBuf>,
    /// Lockstep: the CPU both services share (default: picked from the instance name).
    pub cpu: Option<usize>,
    /// Record every topic to this MCAP file.
    pub record: Option<PathBuf>,
    /// Serve the run live to Foxglove on this address.
    pub foxglove: Option<std::net::SocketAddr>,
    /// Which plant runs the robot.
    pub plant: PlantChoice,
    /// Bound of each start-up step (recorder ready, first state, first command).
    pub start_step: Duration,
    /// The robot file of the run, resolved (its protective limits apply to every plant).
    pub robot: RobotFile,
}

/// The plant behind the stack.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub enum PlantChoice {
    /// The simulated plant (Rapier physics).
    #[default]
    Sim,
    /// The FRI driver, talking to a KUKA robot controller at this address, or to the KRC
    /// emulator (with the simulated physics) started on loopback when none is given.
    Fri(Option<std::net::SocketAddr>),
}

impl PlantChoice {
    /// The service whose node is the plant.
    fn service(&self) -> &'static str {
        match self {
            PlantChoice::Sim => "plant",
            PlantChoice::Fri(_) => "fri-driver",
        }
    }
}

/// A UDP port free on loopback right now, for one stack's FRI link.
pub(crate) fn free_udp_port() -> Result<u16> {
    let socket =
        std::net::UdpSocket::bind(("127.0.0.1", 0)).context("no free UDP port on loopback")?;
    Ok(socket.local_addr()?.port())
}

/// Run a task to its end. `Ok(summary)` also for a failed task; `Err` only when the stack
/// could not be brought up at all.
pub fn run(task: &ResolvedTask, options: &RunOptions) -> Result<Summary> {
    let wall_start = Instant::now();
    let instance = options.instance.clone().unwrap_or_else(fresh_instance);
    // Refused at once if another stack runs under this name; ours until the run's end.
    let claim = claim_instance(&instance)?;
    remove_dead_nodes();
    let mut stack = Stack::open(task, &options.robot, &instance, claim.dir(), options.clock)?;
    stack.watch.set_start_step(options.start_step);
    let exe = match &options.service_exe {
        Some(exe) => exe.clone(),
        None => own_executable()?,
    };
    launch(&mut stack, options, &exe)?;
    let mut reporter = Reporter::new(options.verbosity);
    reporter.line(&format!(
        "task: {} ({} clock, instance {instance})",
        task.task.name,
        options.clock.name()
    ));
    if let Some(address) = options.foxglove {
        reporter.line(&format!(
            "live view: ws://{address} (Foxglove: Open connection, Foxglove WebSocket)"
        ));
    }
    let ros2 = &options.robot.ros2;
    if ros2.enabled {
        reporter.line(&format!(
            "ROS 2: topics under {} on DDS domain {} ({}); `ros2 topic pub --once {} std_msgs/msg/Empty` stops the task",
            ros2.namespace,
            ros2.domain_id,
            ros2.interface
                .map_or("every interface but loopback".to_string(), |a| format!("interface {a}")),
            ros2_msgs::RosTopic::Stop.name(&ros2.namespace),
        ));
    }
    let ending = supervise(&mut stack, task, options, &mut reporter)?;

    // Safe stop. In lockstep after a completed sequence the plant is frozen, waiting for the
    // answer to the state at which the last action ended: simulated time stands still, and
    // stopping it right there keeps the end of the trace deterministic. The same holds after
    // an action the controller failed: it then waits for the next action before answering.
    // Otherwise (a fault) the controller is told to hold still first.
    let frozen = options.clock == ClockMode::Lockstep && matches!(ending, Ending::Verdict(_));
    let confirm = matches!(ending, Ending::Held(_));
    let failure = ending.failure();
    if !frozen {
        let _ = stack.hold();
    }
    // An operator's stop finds the stack healthy: the robot is seen held before the services
    // are stopped, so the stop is a controlled hold, not a shutdown in motion.
    if confirm && !stack.confirm_held(HOLD_CONFIRMATION)? {
        tracing::warn!(
            "the plant did not report holding within {HOLD_CONFIRMATION:?}; stopping it"
        );
    }
    reporter.finish();
    stack.watch.poll()?;
    let killed = stack.services.stop_all(Duration::from_secs(3));
    if !killed.is_empty() {
        tracing::warn!(?killed, "services had to be killed");
    }
    let recorder_killed = killed.contains(&"recorder");
    // Counted from the file's own statistics, beside the states the supervisor saw: a
    // recorder that fell behind is reported, not left to be found in the data.
    let recorded_states = options
        .record
        .as_ref()
        .filter(|_| !recorder_killed)
        .and_then(|path| match recorder::recorded_state_count(path) {
            Ok(count) => Some(count),
            Err(e) => {
                tracing::warn!("{e:#}");
                None
            }
        });
    let record = RunRecord {
        instance,
        clock: options.clock,
        phases: stack.sequencer.phases().to_vec(),
        failure,
        final_state: stack.watch.last_state,
        final_truth: stack.watch.last_truth,
        // A real robot has no ground truth: there the task succeeds when its actions do.
        judge_goal: !matches!(options.plant, PlantChoice::Fri(Some(_))),
        wall_s: wall_start.elapsed().as_secs_f64(),
        cycle_wall_us: stack.watch.wall_per_cycle_us(),
        recording: options.record.as_ref().map(|p| {
            if recorder_killed {
                format!(
                    "{} (incomplete: the recorder had to be killed)",
                    p.display()
                )
            } else {
                p.display().to_string()
            }
        }),
        recorded_states,
    };
    let summary = judge(task, record);
    // The run directory goes with the claim, after the services have stopped.
    drop(stack);
    drop(claim);
    Ok(summary)
}

/// Whatever a killed stack left in shared memory goes before a start.
pub(crate) fn remove_dead_nodes() {
    match runtime::ipc::clean_up_dead_nodes() {
        Ok(0) => {}
        Ok(n) => tracing::info!("removed the resources of {n} dead iceoryx2 nodes"),
        Err(e) => tracing::warn!("could not clean up dead iceoryx2 nodes: {e:#}"),
    }
}

/// Launch the services of the run: the recorder first, if asked for (a recording or the live
/// view), so that it sees the
/// very first state; then the plant (the FRI driver before the emulator, which then sends to
/// the port the driver bound); the controller last.
pub(crate) fn launch(stack: &mut Stack, options: &RunOptions, exe: &Path) -> Result<()> {
    let spec = stack.spec().clone();
    let cpus = runtime::rt::allowed_cpus();
    let placed = match options.clock {
        ClockMode::Realtime => {
            children::realtime_placements(&CoreMap::default_for(&cpus), &options.plant)
        }
        ClockMode::Lockstep => {
            let picked = || children::lockstep_cpu(&spec.instance, &cpus);
            children::lockstep_placements(options.cpu.or_else(picked))
        }
    };
    let off_plant_cpu = children::recorder_cpu(placed.plant.cpu, &cpus);
    // The bridge only subscribes and never holds up a start: DDS discovery takes its own
    // time, and the task does not wait for ROS 2.
    if spec.robot.ros2.enabled {
        stack.launch(exe, &children::ros2_bridge(&spec, off_plant_cpu))?;
    }
    if options.record.is_some() || options.foxglove.is_some() {
        let cpu = off_plant_cpu;
        let recorder = children::recorder(&spec, options.record.as_deref(), options.foxglove, cpu);
        stack.launch(exe, &recorder)?;
        if !recorder::wait_until_ready(&spec.instance, options.start_step)? {
            anyhow::bail!(
                "the recorder did not come up within {} s",
                options.start_step.as_secs_f64()
            );
        }
    }
    // The plant's first state is due a start step after its own launch, however long the
    // recorder took.
    stack.watch.arm();
    match &options.plant {
        PlantChoice::Sim => {
            let plant = children::plant(&spec, placed.plant, options.trace.clone())?;
            stack.launch(exe, &plant)?;
        }
        PlantChoice::Fri(krc) => {
            let emulated = krc.is_none();
            let port = match krc {
                Some(addr) => addr.port(),
                None => free_udp_port()?,
            };
            let krc_ip = krc.map(|addr| addr.ip());
            stack.launch(exe, &children::fri_driver(&spec, krc_ip, port)?)?;
            if emulated {
                stack.launch(exe, &children::krc_sim(&spec, port)?)?;
            }
        }
    }
    stack.launch(exe, &children::controller(&spec, placed.controller))
}

/// How supervising a task ended.
enum Ending {
    /// The sequence's verdict. A lockstep controller then waits for the next action.
    Verdict(Verdict),
    /// A fault the supervisor saw.
    Fault(String),
    /// An operator's request to hold (why, in words).
    Held(String),
}

impl Ending {
    /// Why the task failed, if it did.
    fn failure(self) -> Option<String> {
        match self {
            Ending::Verdict(Verdict::Completed) => None,
            Ending::Verdict(Verdict::Failed(why)) | Ending::Fault(why) | Ending::Held(why) => {
                Some(why)
            }
        }
    }
}

/// Drive the action sequence to its verdict or to the first fault, telling the user as it
/// goes.
fn supervise(
    stack: &mut Stack,
    task: &ResolvedTask,
    options: &RunOptions,
    reporter: &mut Reporter,
) -> Result<Ending> {
    // The live line follows the first goal object.
    let targets = task.task.goal.targets();
    let objects = &task.scene().objects;
    let goal_index = targets
        .first()
        .and_then(|first| objects.iter().position(|o| o.name == *first))
        .unwrap_or(0);
    // Where the robot file allows it, the stack comes up holding and the sequence waits for
    // a start from ROS 2; the task's time budget counts from then.
    let mut waiting = options.robot.ros2.enabled && options.robot.ros2.start_from_ros2;
    let mut started_at = 0.0;
    if waiting {
        reporter.line(&format!(
            "waiting for a start from ROS 2: `ros2 topic pub --once {} std_msgs/msg/Empty`",
            ros2_msgs::RosTopic::Start.name(&options.robot.ros2.namespace)
        ));
    } else if let Some(verdict) = stack.start()? {
        return Ok(Ending::Verdict(verdict));
    }
    loop {
        while let Some((kind, request)) = stack.next_request()? {
            match kind {
                RequestKind::Hold => {
                    let stop = Fault::OperatorStop {
                        source: request.source().to_string(),
                        state: request.state_seq,
                    };
                    reporter.line(&format!("[{:8.3} s] {stop}", stack.watch.plant_time()));
                    return Ok(Ending::Held(stop.to_string()));
                }
                RequestKind::Start if waiting => {
                    waiting = false;
                    started_at = stack.watch.plant_time();
                    reporter.line(&format!(
                        "[{started_at:8.3} s] started from ROS 2 ({})",
                        request.source()
                    ));
                    if let Some(verdict) = stack.start()? {
                        return Ok(Ending::Verdict(verdict));
                    }
                }
                RequestKind::Start => tracing::warn!(
                    "ignoring a start from {}: the task is not waiting for one",
                    request.source()
                ),
            }
        }
        if let Some(status) = stack.services.poll_exited_service(BRIDGE) {
            // Not a safety component: the push goes on, only the ROS 2 view is lost.
            reporter.line(&format!(
                "[{:8.3} s] WARNING: the ROS 2 bridge exited ({status}); the task goes on without it",
                stack.watch.plant_time()
            ));
            tracing::warn!(%status, "the ROS 2 bridge exited; the task goes on");
        }
        if let Some(fault) = fault(stack, task, &options.plant, started_at, waiting)? {
            // Said the moment it is seen; the safe stop follows.
            reporter.line(&format!(
                "[{:8.3} s] FAULT: {fault}",
                stack.watch.plant_time()
            ));
            return Ok(Ending::Fault(fault.to_string()));
        }
        while let Some((step, report)) = stack.next_report()? {
            if let Some(verdict) = tell(reporter, &stack.sequencer, step, &report) {
                return Ok(Ending::Verdict(verdict));
            }
        }
        reporter.status(
            stack.watch.last_state.as_ref(),
            stack.watch.last_truth.as_ref(),
            Some((task.task.goal.position, goal_index)),
        );
        stack.pause()?;
    }
}

/// How long the plant may take to report the hold an operator's stop asked for.
const HOLD_CONFIRMATION: Duration = Duration::from_secs(1);

/// The service name of the ROS 2 bridge.
const BRIDGE: &str = <ros2_bridge::BridgeArgs as children::Child>::NAME;

/// How long a plant that announced its shutdown may take to exit (the FRI driver answers the
/// KRC for 200 ms after it leaves command mode).
const PLANT_EXIT_GRACE: Duration = Duration::from_secs(1);

/// The first reason to stop the task, if there is one now.
/// The task's budget counts from plant time `started_at`, and not while it is `waiting` for
/// its start.
fn fault(
    stack: &mut Stack,
    task: &ResolvedTask,
    plant: &PlantChoice,
    started_at: f64,
    waiting: bool,
) -> Result<Option<Fault>> {
    if signals::stop_requested() {
        return Ok(Some(Fault::Interrupted {
            signal: signals::stop_signal(),
        }));
    }
    if let Some((service, status)) = stack
        .services
        .poll_exit_cause(plant.service(), PLANT_EXIT_GRACE)
    {
        // A driver that stops because the robot controller left command mode says why in
        // its link diagnostics.
        let _ = stack.watch.poll();
        let why = match stack.watch.last_link.map(|l| l.last_fallback) {
            Some(code) if code != 0 && service == "fri-driver" => format!(
                "; the KRC left command mode: {}",
                fri_driver::protocol::describe_fault_code(code as u16)
            ),
            _ => String::new(),
        };
        return Ok(Some(Fault::Exited {
            service,
            status: format!("{status}{why}"),
        }));
    }
    if !waiting && stack.watch.plant_time() - started_at > task.task.timeout {
        return Ok(Some(Fault::TaskTimeout {
            seconds: task.task.timeout,
        }));
    }
    stack.watch.check(&[plant.service(), "controller"])
}

/// Tell the user what one action report changed. The verdict, if it came.
fn tell(
    reporter: &mut Reporter,
    sequencer: &Sequencer,
    step: Result<Step, UnknownCode>,
    report: &ActionStatus,
) -> Option<Verdict> {
    match step {
        Err(e) => {
            tracing::warn!("ignoring a malformed action report: {e}");
            None
        }
        Ok(Step::Ignored) => None,
        Ok(Step::Started { index, at }) => {
            reporter.phase_started(at, index, sequencer.len(), sequencer.name(index));
            None
        }
        Ok(Step::Ended { record, then, .. }) => {
            reporter.line(&format!(
                "[{:8.3} s]   {} {}: {} (max |F| {:.2} N, max |tau_z| {:.3} N·m, moved {:.3} m)",
                record.end_s,
                record.action,
                record.outcome,
                record.reason,
                report.max_force,
                report.max_torque_z,
                report.travelled
            ));
            match then {
                Then::Verdict(verdict) => Some(verdict),
                Then::Send(_) | Then::Wait => None,
            }
        }
    }
}
