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
use iceoryx2::node::Node;
use runtime::clock::{now_ns, Tick, Ticker};
use runtime::gate::{Admitted, CommandGate, GateLimits};
use runtime::ipc::{Inbox, Outbox, Service, TopicKind};
use runtime::plant::{
    idle, last_held, object_poses, robot_state, twist_in_world, GateReports, PlantLoop, Reading,
};
use runtime::protect::Protection;
use runtime::timing::TimingLog;
use runtime::wait::{await_message, plan_for_answer, Receive, WaitSettings, WaitStrategy};
use runtime::{signals, ClockMode};
use shared_types::robot::ProtectiveLimits;
use shared_types::schema::ResolvedTask;
use shared_types::{status, ObjectPoses, RobotState, Topics, TwistCommand, Wrench};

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
    /// The limits that protect the arm, from the robot file.
    pub protective: ProtectiveLimits,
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
            protective: ProtectiveLimits::default(),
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

/// What the world and the sensor tell, as the stack's robot state reports it.
fn reading(sensed: &Sensed) -> Reading {
    Reading {
        tcp: sensed.tcp,
        linear: sensed.tcp_linear,
        angular: sensed.tcp_angular,
        force: sensed.force,
        torque: sensed.torque,
    }
}

/// Run the plant until a termination signal (or `max_cycles`).
pub fn run(task: &ResolvedTask, options: &PlantOptions) -> Result<PlantSummary> {
    runtime::plant::run(Plant::open(task, options)?)
}

/// The plant between cycles.
struct Plant {
    options: PlantOptions,
    states: Outbox<RobotState>,
    truth: Outbox<ObjectPoses>,
    commands: Inbox<TwistCommand>,
    world: World,
    sensor: SensorModel,
    gate: CommandGate,
    reports: GateReports,
    protection: Protection,
    dt_ns: u64,
    trace: Option<Trace>,
    ticker: Ticker,
    realtime: bool,
    timing: Option<TimingLog>,
    deadline_ns: u64,
    newest: Option<TwistCommand>,
    /// The gate's decision of the last cycle, what the next state reports.
    last: Admitted,
    cycle: u64,
    /// Declared last, dropped last: the node outlives its ports.
    _node: Node<Service>,
}

impl Plant {
    /// Opens the ports and builds the world.
    fn open(task: &ResolvedTask, options: &PlantOptions) -> Result<Self> {
        let topics = Topics::new(&options.instance);
        let node = runtime::ipc::node("plant", &options.instance)?;
        let states = Outbox::<RobotState>::open(&node, &topics.robot_state(), TopicKind::Cyclic)?;
        let truth = Outbox::<ObjectPoses>::open(&node, &topics.object_poses(), TopicKind::Cyclic)?;
        let commands =
            Inbox::<TwistCommand>::open(&node, &topics.twist_command(), TopicKind::Cyclic)?;

        let scene = task.scene();
        let limits = &task.task.limits;
        let world = World::new(scene);
        let sensor = SensorModel::new(&scene.sensor.errors);
        let gate = CommandGate::new(GateLimits {
            stale_cycles: limits.stale_command_cycles as u64,
            max_linear: limits.max_linear_speed,
            max_angular: limits.max_angular_speed,
        });
        let dt_ns = (world.dt() * 1e9).round() as u64;
        let trace = options
            .trace
            .as_ref()
            .map(|_| Trace::with_capacity((task.task.timeout / world.dt()) as usize + 1000));
        // On the machine-wide grid, so that a time-triggered controller knows the phase.
        let ticker = Ticker::on_grid(Duration::from_nanos(dt_ns), Duration::ZERO);
        let realtime = options.clock == ClockMode::Realtime;
        let timing = options.timing.as_ref().filter(|_| realtime).map(|_| {
            let cycles = options
                .max_cycles
                .unwrap_or((task.task.timeout / world.dt()) as u64 + 1000);
            TimingLog::with_capacity(cycles as usize + 1)
        });
        tracing::info!(
            instance = %options.instance,
            clock = options.clock.name(),
            objects = scene.objects.len(),
            "plant running, cycle {} µs",
            dt_ns / 1000
        );
        Ok(Plant {
            options: options.clone(),
            states,
            truth,
            commands,
            world,
            sensor,
            gate,
            reports: GateReports::default(),
            protection: Protection::new(options.protective.clone()),
            dt_ns,
            trace,
            ticker,
            realtime,
            timing,
            deadline_ns: options.command_deadline.as_nanos() as u64,
            newest: None,
            last: idle(),
            cycle: 0,
            _node: node,
        })
    }

    /// The world and the sensor model at plant time `stamp_ns`.
    fn sense(&mut self, stamp_ns: u64) -> Sensed {
        let mut sensed = self.world.sense();
        (sensed.force, sensed.torque) =
            self.sensor
                .measure(sensed.force, sensed.torque, stamp_ns as f64 * 1e-9);
        sensed
    }

    /// Publishes this cycle's state, stamped right before it goes out.
    fn publish_state(&mut self, sensed: &Sensed, stamp_ns: u64, tick: Option<Tick>) -> Result<()> {
        let mut state = robot_state(
            self.cycle,
            stamp_ns,
            &reading(sensed),
            &self.last,
            &self.gate,
            &self.protection,
            status::SIMULATED,
        );
        state.sent_ns = now_ns();
        self.states.send(state)?;
        if let (Some(log), Some(tick)) = (self.timing.as_mut(), tick) {
            if let Some(record) = log.cycle(self.cycle) {
                record.tick_ns = tick.deadline_ns;
                record.woke_ns = tick.woke_ns;
                record.state_sent_ns = state.sent_ns;
                record.deadline_ns = tick.deadline_ns + self.deadline_ns;
            }
        }
        Ok(())
    }

    /// Lockstep: waits for the answer to this cycle's state.
    fn await_in_lockstep(&mut self) -> Result<()> {
        // Once the controller has fallen silent, keep holding at the cycle rate rather than
        // stalling a full answer timeout per cycle.
        let timeout = if self.newest.is_none() {
            self.options.startup_timeout
        } else if self.last.status & status::COMMAND_STALE != 0 {
            Duration::from_nanos(self.dt_ns)
        } else {
            self.options.answer_timeout
        };
        await_answer(
            &self.commands,
            &self.states,
            &mut self.newest,
            self.cycle,
            timeout,
        )
    }

    /// Realtime: waits for the answer until the command deadline after `tick`.
    fn await_in_realtime(&mut self, tick: Option<Tick>) -> Result<()> {
        let deadline = tick.map_or(0, |t| t.deadline_ns) + self.deadline_ns;
        let wait = &self.options.wait;
        let plan = plan_for_answer(wait, now_ns(), deadline);
        let cycle = self.cycle;
        let timing = &mut self.timing;
        let newest = &mut self.newest;
        await_message(
            &mut self.commands,
            wait.strategy,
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
                *newest = Some(command);
                command.answers_state >= cycle
            },
        )?;
        if let Some(record) = timing.as_mut().and_then(|log| log.cycle(cycle)) {
            if wait.strategy == WaitStrategy::Poll {
                // A time-triggered read is the deadline: what it finds is on time.
                record.deadline_ns = record.deadline_ns.max(now_ns());
            }
        }
        Ok(())
    }

    /// Passes the newest command through the gate and steps the world with it.
    fn apply(&mut self, sensed: &Sensed) -> Result<()> {
        let admitted = self
            .reports
            .admit(&mut self.gate, self.newest.as_ref(), self.cycle);
        self.last = self.protection.admit(
            admitted,
            &sensed.tcp.translation.vector,
            &sensed.tcp.rotation,
            self.world.dt(),
        );
        let (linear, angular) = twist_in_world(&self.last, &sensed.tcp.rotation);
        self.world.step(linear, angular);
        if self.realtime && self.options.wait.strategy != WaitStrategy::Event {
            // Wake-ups that busy-polling or a timed read left unconsumed; dropped after the
            // step, off the path from state to command.
            self.commands.drop_wake_ups()?;
        }
        if let Some(trace) = self.trace.as_mut() {
            trace.record(
                self.cycle,
                sensed,
                &self.last,
                self.world.object_poses().next(),
            );
        }
        Ok(())
    }
}

impl PlantLoop for Plant {
    type Exit = PlantExit;
    type Summary = PlantSummary;

    fn cycle(&mut self) -> Result<Option<PlantExit>> {
        let tick = self.realtime.then(|| self.ticker.tick());
        let stamp_ns = self.cycle * self.dt_ns;
        let sensed = self.sense(stamp_ns);
        // Checked before the state goes out, so that the state carrying the wrench over the
        // limit also carries the stop.
        self.protection.check_wrench(&Wrench {
            force: sensed.force.into(),
            torque: sensed.torque.into(),
        });
        self.publish_state(&sensed, stamp_ns, tick)?;
        let poses = object_poses(self.cycle, stamp_ns, self.world.object_poses());
        let stop = signals::stop_requested();
        let at_limit = self.options.max_cycles.is_some_and(|max| self.cycle >= max);
        // A realtime plant publishes the ground truth after the answer (below), unless this
        // is its last cycle.
        if !self.realtime || stop || at_limit {
            self.truth.send(poses)?;
        }
        if stop {
            return Ok(Some(PlantExit::Signal));
        }
        if at_limit {
            return Ok(Some(PlantExit::CycleLimit));
        }
        match self.options.clock {
            ClockMode::Lockstep => self.await_in_lockstep()?,
            ClockMode::Realtime => {
                self.await_in_realtime(tick)?;
                // Ground truth is for the supervisor only: published once the answer is in,
                // off the path from state to command.
                self.truth.send(poses)?;
            }
        }
        if signals::stop_requested() {
            return Ok(Some(PlantExit::Signal));
        }
        self.apply(&sensed)?;
        self.cycle += 1;
        Ok(None)
    }

    fn shutdown(self, exit: PlantExit) -> Result<PlantSummary> {
        // Tell the others this is the last state, held still.
        let sensed = self.world.sense();
        let state = robot_state(
            self.cycle,
            self.cycle * self.dt_ns,
            &reading(&sensed),
            &self.last,
            &self.gate,
            &self.protection,
            status::SIMULATED,
        );
        self.states.send(last_held(state))?;
        if let (Some(trace), Some(path)) = (self.trace, self.options.trace.as_ref()) {
            trace.write(path)?;
        }
        let cycle = self.cycle;
        if let (Some(log), Some(path)) = (self.timing, self.options.timing.as_ref()) {
            let late = log.records(cycle).iter().filter(|c| !c.on_time()).count();
            tracing::info!(cycles = cycle, late, "writing the timing log");
            log.write(path, cycle)?;
        }
        let summary = PlantSummary {
            exit,
            cycles: cycle,
            missed: self.gate.missed,
            clamped: self.gate.clamped,
            rejected: self.gate.rejected,
        };
        tracing::info!(?summary, "plant stopped");
        Ok(summary)
    }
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
