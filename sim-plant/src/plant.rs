//! The simulated plant process: the clock of the stack.
//!
//! Each cycle it publishes the robot state (and the ground truth), takes the newest twist
//! command through the [`CommandGate`], and steps the world. In `lockstep` it waits for the
//! command that answers the state it just published; simulated time stands still while it
//! waits, so the robot cannot move on a late command, and the trace depends on nothing but the
//! inputs. In `realtime` it steps on an absolute 1 kHz schedule and holds when the command is
//! stale.
//!
//! A realtime cycle starts on the tick, publishes the state at once, waits (by the configured
//! [`WaitStrategy`]) for the answer until the command deadline, and only then steps the
//! world: the physics runs in the slack of the cycle, not between the tick and the state.
//! With `--timing`, every cycle's timestamps go into a preallocated in-memory log, written
//! once at exit for `supervisor bench`.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::Result;
use nalgebra::{UnitQuaternion, Vector3};
use runtime::clock::{now_ns, Ticker};
use runtime::gate::{Admitted, CommandGate, GateLimits};
use runtime::ipc::{Inbox, Outbox, TopicKind};
use runtime::timing::TimingLog;
use runtime::wait::{await_message, plan_for_answer, Receive, WaitSettings, WaitStrategy};
use runtime::{signals, ClockMode};
use shared_types::schema::ResolvedTask;
use shared_types::{
    status, Frame, ObjectPoses, Pose, RobotState, Topics, Twist, TwistCommand, Wrench, MAX_OBJECTS,
};

use crate::sensor::SensorModel;
use crate::trace::Trace;
use crate::world::{Sensed, World};

/// How the plant runs.
#[derive(Debug, Clone)]
pub struct PlantOptions {
    /// Instance name (topic prefix).
    pub instance: String,
    /// Lockstep or realtime.
    pub clock: ClockMode,
    /// Write a per-cycle trace here at exit.
    pub trace: Option<PathBuf>,
    /// Lockstep: how long to wait for the first command (the controller starting up).
    pub startup_timeout: Duration,
    /// Lockstep: how long to wait for the answer to a state before holding. Generous, so that
    /// a loaded machine never breaks determinism; simulated time stands still meanwhile.
    pub answer_timeout: Duration,
    /// Stop after this many cycles (None: until told to stop).
    pub max_cycles: Option<u64>,
    /// Realtime: how to wait for the answer to each state.
    pub wait: WaitSettings,
    /// Realtime: the answer to a state must arrive this long after the cycle's tick to be
    /// applied in that cycle; the world steps then, with whatever command is newest.
    pub command_deadline: Duration,
    /// Realtime: write every cycle's timestamps here at exit.
    pub timing: Option<PathBuf>,
}

/// Default command deadline: leaves a tenth of the 1 ms cycle for the gate and the physics
/// step (a few tens of µs in release) before the next tick.
pub const DEFAULT_COMMAND_DEADLINE_US: u64 = 900;

impl PlantOptions {
    /// Defaults for an instance and clock mode.
    pub fn new(instance: &str, clock: ClockMode) -> Self {
        Self {
            instance: instance.to_string(),
            clock,
            trace: None,
            startup_timeout: Duration::from_secs(30),
            answer_timeout: Duration::from_secs(2),
            max_cycles: None,
            wait: WaitSettings::default(),
            command_deadline: Duration::from_micros(DEFAULT_COMMAND_DEADLINE_US),
            timing: None,
        }
    }
}

/// Why the plant stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlantExit {
    /// A termination signal.
    Signal,
    /// `max_cycles` reached.
    CycleLimit,
}

/// Counters reported at the end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlantSummary {
    /// Why it stopped.
    pub exit: PlantExit,
    /// Cycles stepped.
    pub cycles: u64,
    /// Cycles held for want of a fresh command.
    pub missed: u64,
    /// Commands clamped.
    pub clamped: u64,
    /// Commands rejected.
    pub rejected: u64,
}

fn to_pose(iso: &nalgebra::Isometry3<f64>) -> Pose {
    let q = iso.rotation.quaternion();
    Pose {
        position: iso.translation.vector.into(),
        orientation: [q.i, q.j, q.k, q.w],
    }
}

fn robot_state(
    seq: u64,
    stamp_ns: u64,
    sensed: &Sensed,
    gate: &CommandGate,
    last: &Admitted,
) -> RobotState {
    RobotState {
        seq,
        stamp_ns,
        tcp_pose: to_pose(&sensed.tcp),
        tcp_twist: Twist {
            linear: sensed.tcp_linear.into(),
            angular: sensed.tcp_angular.into(),
        },
        wrench: Wrench {
            force: sensed.force.into(),
            torque: sensed.torque.into(),
        },
        wrench_frame: Frame::Tool as u32,
        status: last.status | status::SIMULATED,
        applied_command_seq: last.command_seq.unwrap_or(u64::MAX),
        commands_missed: gate.missed,
        commands_clamped: gate.clamped,
        commands_rejected: gate.rejected,
        // Stamped right before publishing.
        sent_ns: 0,
    }
}

/// The admitted twist in the world frame, rotating tool-frame twists by the TCP orientation.
fn world_twist(
    admitted: &Admitted,
    tcp_rotation: &UnitQuaternion<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let linear = Vector3::from(admitted.twist.linear);
    let angular = Vector3::from(admitted.twist.angular);
    match admitted.frame {
        Frame::World => (linear, angular),
        Frame::Tool => (tcp_rotation * linear, tcp_rotation * angular),
    }
}

/// Run the plant until a termination signal (or `max_cycles`).
pub fn run(task: &ResolvedTask, options: &PlantOptions) -> Result<PlantSummary> {
    let topics = Topics::new(&options.instance);
    let node = runtime::ipc::node("plant", &options.instance)?;
    let states = Outbox::<RobotState>::open(&node, &topics.robot_state(), TopicKind::Cyclic)?;
    let truth = Outbox::<ObjectPoses>::open(&node, &topics.object_poses(), TopicKind::Cyclic)?;
    let mut commands =
        Inbox::<TwistCommand>::open(&node, &topics.twist_command(), TopicKind::Cyclic)?;

    let scene = task.scene();
    let limits = &task.task.limits;
    let mut world = World::new(scene);
    let mut sensor = SensorModel::new(&scene.sensor.errors);
    let mut gate = CommandGate::new(GateLimits {
        stale_cycles: limits.stale_command_cycles as u64,
        max_linear: limits.max_linear_speed,
        max_angular: limits.max_angular_speed,
    });
    let dt_ns = (world.dt() * 1e9).round() as u64;
    let mut trace = options
        .trace
        .as_ref()
        .map(|_| Trace::with_capacity((task.task.timeout / world.dt()) as usize + 1000));
    // On the machine-wide grid, so that a time-triggered controller knows the phase.
    let mut ticker = Ticker::on_grid(Duration::from_nanos(dt_ns), Duration::ZERO);
    let realtime = options.clock == ClockMode::Realtime;
    let mut timing = options.timing.as_ref().filter(|_| realtime).map(|_| {
        let cycles = options
            .max_cycles
            .unwrap_or((task.task.timeout / world.dt()) as u64 + 1000);
        TimingLog::with_capacity(cycles as usize + 1)
    });
    let deadline_ns = options.command_deadline.as_nanos() as u64;
    let mut newest: Option<TwistCommand> = None;
    let mut last = Admitted {
        twist: Twist::default(),
        frame: Frame::World,
        status: status::HOLDING,
        command_seq: None,
    };
    let mut cycle: u64 = 0;
    let mut reported_rejection = false;
    let mut was_stale = false;
    let mut last_stale_report: Option<Instant> = None;
    tracing::info!(
        instance = %options.instance,
        clock = options.clock.name(),
        objects = scene.objects.len(),
        "plant running, cycle {} µs",
        dt_ns / 1000
    );

    let exit = loop {
        let tick = realtime.then(|| ticker.tick());
        let stamp_ns = cycle * dt_ns;
        let mut sensed = world.sense();
        (sensed.force, sensed.torque) =
            sensor.measure(sensed.force, sensed.torque, stamp_ns as f64 * 1e-9);
        let mut state = robot_state(cycle, stamp_ns, &sensed, &gate, &last);
        state.sent_ns = now_ns();
        states.send(state)?;
        if let (Some(log), Some(tick)) = (timing.as_mut(), tick) {
            if let Some(record) = log.cycle(cycle) {
                record.tick_ns = tick.deadline_ns;
                record.woke_ns = tick.woke_ns;
                record.state_sent_ns = state.sent_ns;
                record.deadline_ns = tick.deadline_ns + deadline_ns;
            }
        }
        let mut poses = ObjectPoses {
            seq: cycle,
            stamp_ns,
            ..Default::default()
        };
        for (slot, pose) in poses
            .poses
            .iter_mut()
            .zip(world.object_poses())
            .take(MAX_OBJECTS)
        {
            *slot = to_pose(&pose);
            poses.count += 1;
        }
        let stop = signals::stop_requested();
        let at_limit = options.max_cycles.is_some_and(|max| cycle >= max);
        // A realtime plant publishes the ground truth after the answer (below), unless this
        // is its last cycle.
        if !realtime || stop || at_limit {
            truth.send(poses)?;
        }
        if stop {
            break PlantExit::Signal;
        }
        if at_limit {
            break PlantExit::CycleLimit;
        }

        match options.clock {
            ClockMode::Lockstep => {
                // Once the controller has fallen silent, keep holding at the cycle rate
                // rather than stalling a full answer timeout per cycle.
                let timeout = if newest.is_none() {
                    options.startup_timeout
                } else if last.status & status::COMMAND_STALE != 0 {
                    Duration::from_nanos(dt_ns)
                } else {
                    options.answer_timeout
                };
                await_answer(&commands, &states, &mut newest, cycle, timeout)?;
            }
            ClockMode::Realtime => {
                let deadline = tick.map_or(0, |t| t.deadline_ns) + deadline_ns;
                let plan = plan_for_answer(&options.wait, now_ns(), deadline);
                await_message(
                    &mut commands,
                    options.wait.strategy,
                    &plan,
                    |command: TwistCommand| {
                        if let Some(log) = timing.as_mut() {
                            log.answer(
                                command.answers_state,
                                command.state_received_ns,
                                command.sent_ns,
                                now_ns(),
                            );
                        }
                        newest = Some(command);
                        command.answers_state >= cycle
                    },
                )?;
                if let Some(record) = timing.as_mut().and_then(|log| log.cycle(cycle)) {
                    if options.wait.strategy == WaitStrategy::Poll {
                        // A time-triggered read is the deadline: what it finds is on time.
                        record.deadline_ns = record.deadline_ns.max(now_ns());
                    }
                }
                // Ground truth is for the supervisor only: published once the answer is in,
                // off the path from state to command.
                truth.send(poses)?;
            }
        }
        if signals::stop_requested() {
            break PlantExit::Signal;
        }

        last = gate.admit(newest.as_ref(), cycle);
        if last.status & status::COMMAND_REJECTED != 0 && !reported_rejection {
            reported_rejection = true;
            if let Some(why) = gate.first_rejection {
                tracing::error!("rejected a twist command ({why}); holding still");
            }
        }
        // Say when holding starts, at most once a second (a loaded machine may make the
        // controller late now and then; every held cycle is counted in the state anyway).
        let stale = last.status & status::COMMAND_STALE != 0;
        if stale
            && !was_stale
            && last_stale_report.is_none_or(|t: Instant| t.elapsed() >= Duration::from_secs(1))
        {
            last_stale_report = Some(Instant::now());
            tracing::warn!(
                cycle,
                missed = gate.missed,
                "no fresh twist command; holding still"
            );
        }
        was_stale = stale;
        let (linear, angular) = world_twist(&last, &sensed.tcp.rotation);
        world.step(linear, angular);
        if realtime && options.wait.strategy != WaitStrategy::Event {
            // Wake-ups that busy-polling or a timed read left unconsumed; dropped after the
            // step, off the path from state to command.
            commands.drop_wake_ups()?;
        }
        if let Some(trace) = trace.as_mut() {
            trace.record(cycle, &sensed, &last, world.object_poses().next());
        }
        cycle += 1;
    };

    // Tell the others this is the last state, held still.
    let sensed = world.sense();
    last = Admitted {
        status: status::HOLDING | status::SHUTTING_DOWN,
        ..last
    };
    states.send(robot_state(cycle, cycle * dt_ns, &sensed, &gate, &last))?;
    if let (Some(trace), Some(path)) = (trace, options.trace.as_ref()) {
        trace.write(path)?;
    }
    if let (Some(log), Some(path)) = (timing, options.timing.as_ref()) {
        let late = log.records(cycle).iter().filter(|c| !c.on_time()).count();
        tracing::info!(cycles = cycle, late, "writing the timing log");
        log.write(path, cycle)?;
    }
    let summary = PlantSummary {
        exit,
        cycles: cycle,
        missed: gate.missed,
        clamped: gate.clamped,
        rejected: gate.rejected,
    };
    tracing::info!(?summary, "plant stopped");
    Ok(summary)
}

/// Lockstep: wait until the newest command answers `cycle`, or until `timeout` passes.
fn await_answer(
    commands: &Inbox<TwistCommand>,
    states: &Outbox<RobotState>,
    newest: &mut Option<TwistCommand>,
    cycle: u64,
    timeout: Duration,
) -> Result<()> {
    let started = Instant::now();
    loop {
        if let Some(command) = commands.latest()? {
            *newest = Some(command);
        }
        if newest.is_some_and(|c| c.answers_state >= cycle) || signals::stop_requested() {
            return Ok(());
        }
        let waited = started.elapsed();
        if waited >= timeout {
            return Ok(());
        }
        // Bounded sleeps so a signal, a lost notification or a late-joining subscriber (which
        // gets the newest state on the refresh) never stalls the plant for long.
        commands.wait((timeout - waited).min(Duration::from_millis(20)))?;
        states.refresh()?;
    }
}
