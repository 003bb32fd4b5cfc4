//! The controller process: answers every robot state with one twist command computed by the
//! current action, and reports each action's start and end to the supervisor.
//!
//! It knows only the current action, never the sequence. In `lockstep`, when an action ends it
//! waits for the supervisor's next action before answering the state at which it ended, so the
//! command for that state is the same in every run. In `realtime` it answers "hold" meanwhile
//! and never blocks the 1 kHz loop on the supervisor.

use std::time::{Duration, Instant};

use anyhow::{bail, Result};
use runtime::clock::now_ns;
use runtime::gate::clamp_components;
use runtime::ipc::{Inbox, Outbox, TopicKind};
use runtime::wait::{await_message, plan_for_next_cycle, Receive, WaitSettings, WaitStrategy};
use runtime::{signals, ClockMode};
use shared_types::schema::ResolvedTask;
use shared_types::{
    command_flags, status, ActionCommand, ActionOrder, ActionOutcome, ActionStatus, EndReason,
    Frame, RobotState, Topics, Twist, TwistCommand,
};

use crate::actions::{validate_state, ActionRunner, Step};
use crate::laws::FreeMotion;

/// How the controller runs.
#[derive(Debug, Clone)]
pub struct ControllerOptions {
    /// Instance name.
    pub instance: String,
    /// Lockstep or realtime.
    pub clock: ClockMode,
    /// Lockstep: longest wait for the supervisor's next action before giving up.
    pub action_timeout: Duration,
    /// Realtime: how to wait for each state.
    pub wait: WaitSettings,
}

struct Ports {
    states: Inbox<RobotState>,
    commands: Outbox<TwistCommand>,
    actions: Inbox<ActionCommand>,
    reports: Outbox<ActionStatus>,
}

/// Sensor offsets found by calibration, subtracted from every measured wrench. They belong to
/// the sensor, not to an action, so they outlive the action that measured them.
#[derive(Debug, Default)]
struct Calibration {
    offsets: [f64; 6],
}

impl Calibration {
    fn apply(&self, state: &RobotState) -> RobotState {
        let mut s = *state;
        for i in 0..3 {
            s.wrench.force[i] -= self.offsets[i];
            s.wrench.torque[i] -= self.offsets[i + 3];
        }
        s
    }

    fn add(&mut self, offsets: &[f64; 6]) {
        for (o, d) in self.offsets.iter_mut().zip(offsets) {
            *o += d;
        }
    }
}

struct Controller {
    ports: Ports,
    calibration: Calibration,
    /// The free-motion force the last translate measured: like the calibration it belongs to
    /// the sensor and the tool, not to the action that measured it, and the pushes after it
    /// judge contact loss against it.
    free_motion: Option<FreeMotion>,
    max_linear: f64,
    max_angular: f64,
    runner: Option<ActionRunner>,
    command_seq: u64,
    clamped: u64,
    /// When the state being answered was received (`CLOCK_MONOTONIC` ns), echoed in the
    /// command so that the plant can time both hops and the compute in between.
    state_received_ns: u64,
}

impl Controller {
    fn send(&mut self, state: &RobotState, mut twist: Twist, hold: bool) -> Result<()> {
        let clamped = clamp_components(&mut twist.linear, self.max_linear)
            | clamp_components(&mut twist.angular, self.max_angular);
        if clamped {
            self.clamped += 1;
        }
        self.command_seq += 1;
        self.ports.commands.send(TwistCommand {
            seq: self.command_seq,
            answers_state: state.seq,
            action_seq: self.runner.as_ref().map_or(0, |r| r.seq()),
            twist,
            frame: Frame::Tool as u32,
            flags: if hold { command_flags::HOLD } else { 0 },
            state_received_ns: self.state_received_ns,
            sent_ns: now_ns(),
        })
    }

    /// Take the newest action the supervisor sent, if any, reporting its start at `state_seq`.
    fn take_action(&mut self, state_seq: u64) -> Result<bool> {
        let mut took = false;
        while let Some(command) = self.ports.actions.next()? {
            let order = match ActionOrder::try_from(command) {
                Ok(order) => order,
                Err(e) => bail!("action {}: {e}", command.seq),
            };
            let runner = ActionRunner::new(order).with_free_motion(self.free_motion);
            tracing::debug!(
                seq = command.seq,
                kind = runner.kind().name(),
                "action received"
            );
            self.ports.reports.send(runner.report(
                state_seq,
                ActionOutcome::Started,
                EndReason::None,
            ))?;
            self.runner = Some(runner);
            took = true;
        }
        Ok(took)
    }

    /// Lockstep: block until the supervisor sends an action.
    fn await_action(&mut self, state_seq: u64, timeout: Duration) -> Result<bool> {
        let started = Instant::now();
        loop {
            if self.take_action(state_seq)? {
                return Ok(true);
            }
            if signals::stop_requested() || started.elapsed() >= timeout {
                return Ok(false);
            }
            self.ports.actions.wait(Duration::from_millis(50))?;
        }
    }

    /// Answer one state.
    fn answer(&mut self, state: &RobotState, options: &ControllerOptions) -> Result<()> {
        self.take_action(state.seq)?;
        if let Err(field) = validate_state(state) {
            tracing::error!(
                seq = state.seq,
                "invalid robot state: non-finite or malformed `{field}`; holding still"
            );
            if let Some(runner) = self.runner.take() {
                let mut report =
                    runner.report(state.seq, ActionOutcome::Failed, EndReason::BadInput);
                report.set_detail(field);
                self.ports.reports.send(report)?;
            }
            return self.send(state, Twist::default(), true);
        }
        loop {
            let Some(runner) = self.runner.as_mut() else {
                if options.clock == ClockMode::Lockstep
                    && self.await_action(state.seq, options.action_timeout)?
                {
                    continue;
                }
                return self.send(state, Twist::default(), true);
            };
            let corrected = self.calibration.apply(state);
            let step = runner.step(&corrected);
            if let Some(offsets) = runner.take_calibration() {
                self.calibration.add(&offsets);
                tracing::info!(seq = state.seq, offsets = ?self.calibration.offsets, "sensor calibrated");
            }
            if let Some(free) = runner.take_free_motion() {
                tracing::info!(
                    seq = state.seq,
                    mean = free.mean,
                    sigma = free.sigma,
                    "free-motion force measured"
                );
                self.free_motion = Some(free);
            }
            match step {
                Step::Move(twist) => return self.send(state, twist, false),
                Step::End(outcome, reason) => {
                    let report = runner.report(state.seq, outcome, reason);
                    self.ports.reports.send(report)?;
                    self.runner = None;
                }
            }
        }
    }
}

/// Run the controller until a termination signal or the plant's last state.
pub fn run(task: &ResolvedTask, options: &ControllerOptions) -> Result<()> {
    let topics = Topics::new(&options.instance);
    let node = runtime::ipc::node("controller", &options.instance)?;
    let ports = Ports {
        states: Inbox::open(&node, &topics.robot_state(), TopicKind::Cyclic)?,
        commands: Outbox::open(&node, &topics.twist_command(), TopicKind::Cyclic)?,
        actions: Inbox::open(&node, &topics.action_command(), TopicKind::Ordered)?,
        reports: Outbox::open(&node, &topics.action_status(), TopicKind::Ordered)?,
    };
    let mut controller = Controller {
        ports,
        calibration: Calibration::default(),
        free_motion: None,
        max_linear: task.task.limits.max_linear_speed,
        max_angular: task.task.limits.max_angular_speed,
        runner: None,
        command_seq: 0,
        clamped: 0,
        state_received_ns: 0,
    };
    let period_ns = (task.scene().physics.dt * 1e9).round() as u64;
    tracing::info!(instance = %options.instance, clock = options.clock.name(), "controller running");
    let mut last_seq: Option<u64> = None;
    let mut last_state_at = Instant::now();
    let mut reported_silence = false;
    let mut skipped: u64 = 0;
    while !signals::stop_requested() {
        let state = match options.clock {
            ClockMode::Lockstep => controller.ports.states.latest()?.map(|s| (s, now_ns())),
            ClockMode::Realtime => next_state(
                &mut controller.ports.states,
                &options.wait,
                last_seq,
                period_ns,
            )?,
        };
        let Some((state, received_ns)) =
            state.filter(|(s, _)| last_seq.is_none_or(|last| s.seq > last))
        else {
            if options.clock == ClockMode::Lockstep {
                controller.ports.states.wait(Duration::from_millis(20))?;
            }
            // Nothing to answer: the plant holds by itself. Say so once.
            if !reported_silence
                && last_seq.is_some()
                && last_state_at.elapsed() > Duration::from_millis(500)
            {
                reported_silence = true;
                tracing::warn!("no robot state for 500 ms; not commanding");
            }
            continue;
        };
        // States are answered newest first; older ones are never acted on, skipped ones counted.
        if let Some(last) = last_seq {
            skipped += state.seq - last - 1;
        }
        last_seq = Some(state.seq);
        controller.state_received_ns = received_ns;
        last_state_at = Instant::now();
        reported_silence = false;
        if state.status & status::SHUTTING_DOWN != 0 {
            tracing::info!(seq = state.seq, "plant is shutting down");
            break;
        }
        controller.answer(&state, options)?;
        if options.clock == ClockMode::Realtime && options.wait.strategy != WaitStrategy::Event {
            // Busy-polling and time-triggered reads leave the plant's wake-ups unconsumed;
            // dropped here, after the answer is out, they cost the cycle nothing.
            controller.ports.states.drop_wake_ups()?;
        }
    }
    tracing::info!(
        commands = controller.command_seq,
        clamped = controller.clamped,
        skipped_states = skipped,
        "controller stopped"
    );
    Ok(())
}

/// Realtime: wait by the configured strategy for a state newer than `last_seq`. Returns it
/// with the time it was read, or None if none came within the bounded wait (20 ms, or one
/// cycle for `poll`), so that the caller still checks for signals and silence. The plant
/// ticks on the `CLOCK_MONOTONIC` grid of its cycle, so the controller knows when the next
/// state is due without being told ([`plan_for_next_cycle`]).
fn next_state(
    states: &mut Inbox<RobotState>,
    wait: &WaitSettings,
    last_seq: Option<u64>,
    period_ns: u64,
) -> Result<Option<(RobotState, u64)>> {
    let plan = plan_for_next_cycle(wait, now_ns(), period_ns);
    let mut newest = None;
    await_message(states, wait.strategy, &plan, |s: RobotState| {
        if last_seq.is_some_and(|last| s.seq <= last) {
            return false;
        }
        newest = Some((s, now_ns()));
        true
    })?;
    Ok(newest)
}
