//! `supervisor run`: launch the stack for one task, drive the action sequence, watch health,
//! and end with a summary. Every exit path stops the robot and reaps the services.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use runtime::ipc::{Inbox, Outbox, TopicKind};
use runtime::{signals, ClockMode};
use shared_types::schema::ResolvedTask;
use shared_types::{ActionCommand, ActionOrder, ActionOutcome, ActionStatus, EndReason, Topics};

use crate::health::{Fault, Limits, Watch};
use crate::launch::{fresh_instance, own_executable, run_dir, LaunchSpec, Services};
use crate::summary::{judge_objects, PhaseRecord, Summary};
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
    /// Which plant runs the robot.
    pub plant: PlantChoice,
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
fn free_udp_port() -> Result<u16> {
    let socket =
        std::net::UdpSocket::bind(("127.0.0.1", 0)).context("no free UDP port on loopback")?;
    Ok(socket.local_addr()?.port())
}

/// A CPU other than the one the lockstep services were given (`--cpu N` in their
/// arguments), if the machine has one.
fn recorder_cpu(service_args: &[String]) -> Option<usize> {
    let taken: usize = service_args
        .iter()
        .position(|a| a == "--cpu")
        .and_then(|i| service_args.get(i + 1))
        .and_then(|c| c.parse().ok())?;
    runtime::rt::allowed_cpus()
        .into_iter()
        .find(|c| *c != taken)
}

/// The CPU for a lockstep instance: one of the allowed CPUs, picked by the instance name so
/// that concurrent stacks spread over the machine.
fn lockstep_cpu(instance: &str) -> usize {
    let cpus = runtime::rt::allowed_cpus();
    let hash = instance.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| {
        (h ^ b as u64).wrapping_mul(0x1000_0000_01b3)
    });
    cpus[(hash % cpus.len() as u64) as usize]
}

/// The supervisor's ports on an instance: actions out, action reports in, and the health
/// watch on every cyclic topic.
pub(crate) fn supervisor_ports(
    node: &iceoryx2::node::Node<runtime::ipc::Service>,
    instance: &str,
    clock: ClockMode,
) -> Result<(Outbox<ActionCommand>, Inbox<ActionStatus>, Watch)> {
    let topics = Topics::new(instance);
    let actions =
        Outbox::<ActionCommand>::open(node, &topics.action_command(), TopicKind::Ordered)?;
    let reports = Inbox::<ActionStatus>::open(node, &topics.action_status(), TopicKind::Ordered)?;
    let watch = Watch::new(
        Inbox::open(node, &topics.robot_state(), TopicKind::Cyclic)?,
        Inbox::open(node, &topics.twist_command(), TopicKind::Cyclic)?,
        Inbox::open(node, &topics.object_poses(), TopicKind::Cyclic)?,
        Inbox::open(node, &topics.link_diagnostics(), TopicKind::Cyclic)?,
        instance,
        Limits::for_clock(clock),
    );
    Ok((actions, reports, watch))
}

/// Run a task to its end. `Ok(summary)` also for a failed task; `Err` only when the stack
/// could not be brought up at all.
pub fn run(task: &ResolvedTask, options: &RunOptions) -> Result<Summary> {
    let wall_start = Instant::now();
    let instance = options.instance.clone().unwrap_or_else(fresh_instance);
    let dir = run_dir(&instance);
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let task_file = dir.join("task.toml");
    let text = toml::to_string(&task.task).context("cannot serialise the task")?;
    std::fs::write(&task_file, text)
        .with_context(|| format!("cannot write {}", task_file.display()))?;

    // Whatever a killed stack left in shared memory goes before we start.
    match runtime::ipc::clean_up_dead_nodes() {
        Ok(0) => {}
        Ok(n) => tracing::info!("removed the resources of {n} dead iceoryx2 nodes"),
        Err(e) => tracing::warn!("could not clean up dead iceoryx2 nodes: {e:#}"),
    }

    let node = runtime::ipc::node("supervisor", &instance)?;
    let (actions, reports, mut watch) = supervisor_ports(&node, &instance, options.clock)?;

    let exe = match &options.service_exe {
        Some(exe) => exe.clone(),
        None => own_executable()?,
    };
    let spec = LaunchSpec {
        instance: &instance,
        task_file: &task_file,
        clock: options.clock,
        exe: &exe,
    };
    let mut services = Services::default();
    let mut plant_extra = Vec::new();
    if let Some(trace) = &options.trace {
        plant_extra.push("--trace".to_string());
        plant_extra.push(trace.display().to_string());
    }
    // In realtime the plant (the clock) outranks the controller; both try SCHED_FIFO and fall
    // back with a warning where the machine refuses it.
    let mut controller_extra = Vec::new();
    match options.clock {
        ClockMode::Realtime => {
            plant_extra.extend(["--rt-priority".to_string(), "80".to_string()]);
            controller_extra.extend(["--rt-priority".to_string(), "70".to_string()]);
            // The default wait strategy busy-polls within a short window, which pays only when
            // each service has a CPU of its own; where they must share one, they sleep on
            // events instead (`supervisor bench` measures both).
            let cores = runtime::rt::CoreMap::default_for(&runtime::rt::allowed_cpus());
            for (extra, cpu) in [
                (&mut plant_extra, cores.plant),
                (&mut controller_extra, cores.controller),
            ] {
                if let Some(cpu) = cpu {
                    extra.extend(["--cpu".to_string(), cpu.to_string()]);
                }
                if cores.is_shared() {
                    extra.extend(["--wait-strategy".to_string(), "event".to_string()]);
                }
            }
            // The FRI link's cycle is the robot controller's, not on this machine's 1 ms grid
            // that the controller's spin window follows.
            if !cores.is_shared() && options.plant != PlantChoice::Sim {
                controller_extra.extend(["--wait-strategy".to_string(), "event".to_string()]);
            }
            // With the KRC emulator on this machine, idle states held off made its link miss
            // answers (measured on a 2-vCPU VM); a real KRC is a machine of its own.
            if options.plant == PlantChoice::Fri(None) {
                controller_extra.push("--keep-idle-states".to_string());
            }
        }
        ClockMode::Lockstep => {
            // Lockstep services take turns and never run at once: on one core each hand-over
            // is a same-core wake-up (a few µs) instead of a cross-core one (tens of µs on a
            // VM), which makes the simulation several times faster. Different instances
            // spread over the cores.
            let cpu = options.cpu.unwrap_or_else(|| lockstep_cpu(&instance));
            for extra in [&mut plant_extra, &mut controller_extra] {
                extra.extend(["--cpu".to_string(), cpu.to_string()]);
            }
        }
    }
    if let Some(path) = &options.record {
        // The recorder subscribes first, so that it sees the very first state. In lockstep it
        // stays off the services' CPU.
        let mut args = vec!["--out".to_string(), path.display().to_string()];
        if let Some(cpu) = recorder_cpu(&plant_extra) {
            args.extend(["--cpu".to_string(), cpu.to_string()]);
        }
        services.launch_with("recorder", &spec, &args)?;
        if !recorder::wait_until_ready(&instance, Duration::from_secs(10))? {
            anyhow::bail!("the recorder did not come up within 10 s");
        }
    }
    match &options.plant {
        PlantChoice::Sim => services.launch("plant", &spec, &plant_extra)?,
        PlantChoice::Fri(krc) => {
            // The driver binds its port first; then the emulator, if any, starts sending.
            let (bind, port) = match krc {
                Some(addr) => (None, addr.port()),
                None => (Some("127.0.0.1".to_string()), free_udp_port()?),
            };
            let mut driver_args = vec![
                "--rt-priority".to_string(),
                "80".to_string(),
                "--port".to_string(),
                port.to_string(),
            ];
            if let Some(bind) = bind {
                // The emulator runs here: see `--keep-idle-states` above.
                driver_args.extend(["--bind".to_string(), bind, "--keep-idle-states".to_string()]);
            }
            services.launch("fri-driver", &spec, &driver_args)?;
            if krc.is_none() {
                let args = [
                    "--task".to_string(),
                    task_file.display().to_string(),
                    "--clock".to_string(),
                    "realtime".to_string(),
                    "--port".to_string(),
                    port.to_string(),
                    "--rt-priority".to_string(),
                    "90".to_string(),
                    // The real thresholds are not public; on a shared machine the strict
                    // defaults trip over scheduling hiccups a lab PC would not have.
                    "--lenient-quality".to_string(),
                ];
                services.launch_with("krc-sim", &spec, &args)?;
            }
        }
    }
    services.launch("controller", &spec, &controller_extra)?;
    let mut reporter = Reporter::new(options.verbosity);
    reporter.line(&format!(
        "task: {} ({} clock, instance {instance})",
        task.task.name,
        options.clock.name()
    ));
    // The live line follows the first goal object.
    let first_target = task.task.goal.targets()[0];
    let goal_index = task
        .scene()
        .objects
        .iter()
        .position(|o| o.name == first_target)
        .unwrap_or(0);

    let sequence = &task.task.actions;
    let mut next_index = 0usize;
    let mut phases: Vec<PhaseRecord> = Vec::new();
    let mut failure: Option<String> = None;
    // Set when the controller reported an action as failed (it is then waiting for the next).
    let mut action_failed = false;
    let mut started_at: Option<f64> = None;

    let send_next = |index: usize| -> Result<()> { actions.send(task.task.command(index)) };
    send_next(0)?;
    next_index = next_index.max(1);

    'supervise: loop {
        let fault = if signals::stop_requested() {
            Some(Fault::Interrupted {
                signal: signals::stop_signal(),
            })
        } else if let Some((service, status)) = services.poll_exited() {
            // A driver that stops because the robot controller left command mode says why
            // in its link diagnostics.
            let _ = watch.poll();
            let why = match watch.last_link.map(|l| l.last_fallback) {
                Some(code) if code != 0 && service == "fri-driver" => format!(
                    "; the KRC left command mode: {}",
                    fri_driver::protocol::describe_fault_code(code as u16)
                ),
                _ => String::new(),
            };
            Some(Fault::Exited {
                service,
                status: format!("{status}{why}"),
            })
        } else if watch.plant_time() > task.task.timeout {
            Some(Fault::TaskTimeout {
                seconds: task.task.timeout,
            })
        } else {
            watch.check(&[options.plant.service(), "controller"])?
        };
        if let Some(fault) = fault {
            // Said the moment it is seen; the safe stop follows.
            reporter.line(&format!("[{:8.3} s] FAULT: {fault}", watch.plant_time()));
            failure = Some(fault.to_string());
            break;
        }
        while let Some(report) = reports.next()? {
            let Some(index) = (report.action_seq as usize)
                .checked_sub(1)
                .filter(|i| *i < sequence.len())
            else {
                continue;
            };
            let name = sequence[index].name();
            let at = report.state_seq as f64 * task.scene().physics.dt;
            let outcome = ActionOutcome::try_from(report.outcome);
            let reason = EndReason::try_from(report.reason).unwrap_or(EndReason::None);
            match outcome {
                Ok(ActionOutcome::Started) => {
                    started_at = Some(at);
                    reporter.phase_started(at, index, sequence.len(), name);
                }
                Ok(ended) => {
                    let done = ended == ActionOutcome::Done;
                    let record = PhaseRecord {
                        action: name.to_string(),
                        start_s: started_at.unwrap_or(at),
                        end_s: at,
                        outcome: if done { "done" } else { "failed" }.to_string(),
                        reason: reason.describe().to_string(),
                        max_force: report.max_force,
                        max_torque_z: report.max_torque_z,
                    };
                    reporter.line(&format!(
                        "[{at:8.3} s]   {name} {}: {} (max |F| {:.2} N, max |tau_z| {:.3} N·m, moved {:.3} m)",
                        record.outcome, record.reason, report.max_force, report.max_torque_z, report.travelled
                    ));
                    phases.push(record);
                    if !done {
                        action_failed = true;
                        let detail = match report.detail() {
                            "" => String::new(),
                            d => format!(" (`{d}`)"),
                        };
                        failure = Some(format!(
                            "action {} ({name}) failed: {}{detail}",
                            index + 1,
                            reason.describe()
                        ));
                        break 'supervise;
                    }
                    if index + 1 == sequence.len() {
                        break 'supervise;
                    }
                    if next_index == index + 1 {
                        send_next(next_index)?;
                        next_index += 1;
                    }
                }
                Err(e) => tracing::warn!("ignoring a malformed action report: {e}"),
            }
        }
        reporter.status(
            watch.last_state.as_ref(),
            watch.last_truth.as_ref(),
            Some((task.task.goal.position, goal_index)),
        );
        reports.wait(Duration::from_millis(5))?;
        actions.refresh()?;
    }

    // Safe stop. In lockstep after a completed sequence the plant is frozen, waiting for the
    // answer to the state at which the last action ended: simulated time stands still, and
    // stopping it right there keeps the end of the trace deterministic. The same holds after
    // an action the controller failed: it then waits for the next action before answering.
    // Otherwise the controller is told to hold still first.
    let frozen = options.clock == ClockMode::Lockstep && (failure.is_none() || action_failed);
    if !frozen {
        let _ = actions.send(ActionOrder::idle(sequence.len() as u64 + 1).command());
    }
    reporter.finish();
    watch.poll()?;
    let final_truth = watch.last_truth;
    let final_state = watch.last_state;
    let killed = services.stop_all(Duration::from_secs(3));
    if !killed.is_empty() {
        tracing::warn!(?killed, "services had to be killed");
    }
    let wall_s = wall_start.elapsed().as_secs_f64();

    let objects = final_truth.map_or_else(Vec::new, |truth| judge_objects(task, &truth));
    let delivered = objects.iter().filter(|o| o.delivered).count();
    let required = task.task.goal.required();
    let goal_met = !objects.is_empty() && delivered >= required;
    let (position_error, yaw_change_deg, object_position) = match objects.first() {
        Some(first) => (first.position_error, first.yaw_change_deg, first.position),
        None => (f64::NAN, f64::NAN, [f64::NAN; 2]),
    };
    // A real robot has no ground truth: there the task succeeds when its actions do.
    let judged = !matches!(options.plant, PlantChoice::Fri(Some(_)));
    if failure.is_none() && judged && !goal_met {
        failure = Some(if objects.is_empty() {
            "no ground truth received from the plant".to_string()
        } else if objects.len() > 1 {
            format!(
                "goal missed: {delivered} of {} objects delivered, {required} needed",
                objects.len()
            )
        } else {
            format!(
                "goal missed: {:.1} mm from the goal (tolerance {:.1}), yaw changed {:.2}° (tolerance {:.1})",
                position_error * 1000.0,
                task.task.goal.position_tolerance * 1000.0,
                yaw_change_deg,
                task.task.goal.yaw_tolerance_deg
            )
        });
    }
    let contact_lost = EndReason::ContactLost.describe();
    let contact_lost_s = phases
        .iter()
        .find(|p| p.reason == contact_lost)
        .map(|p| p.end_s);
    let simulated_s = final_state.map_or(0.0, |s| s.stamp_ns as f64 * 1e-9);
    std::fs::remove_file(&task_file).ok();
    std::fs::remove_dir(&dir).ok();
    Ok(Summary {
        task: task.task.name.clone(),
        instance,
        clock: options.clock.name().to_string(),
        success: failure.is_none(),
        failure,
        max_force: phases.iter().map(|p| p.max_force).fold(0.0, f64::max),
        max_torque_z: phases.iter().map(|p| p.max_torque_z).fold(0.0, f64::max),
        contact_lost_s,
        phases,
        objects,
        delivered,
        required,
        object_position,
        goal_position: task.task.goal.position,
        position_error,
        yaw_change_deg,
        goal_met,
        simulated_s,
        wall_s,
        speed_ratio: if wall_s > 0.0 {
            simulated_s / wall_s
        } else {
            0.0
        },
        recording: options.record.as_ref().map(|p| p.display().to_string()),
        cycles: final_state.map_or(0, |s| s.seq),
        missed_commands: final_state.map_or(0, |s| s.commands_missed),
        clamped_commands: final_state.map_or(0, |s| s.commands_clamped),
        rejected_commands: final_state.map_or(0, |s| s.commands_rejected),
    })
}
