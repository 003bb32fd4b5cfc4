//! The FRI driver process: the stack's plant on the real KUKA LWR 4+, a drop-in replacement
//! for the simulated plant.
//!
//! The KRC is the clock. For each measurement (MSR) the driver
//! 1. steps the start/stop handshake ([`handshake`]),
//! 2. passes the newest twist command through the plant's [`CommandGate`],
//! 3. answers with exactly one command (CMD) to the measurement's sender (the newest one,
//!    when the driver has fallen behind and several wait): the setpoint mirrored while the
//!    KRC does not execute commands, the admitted twist integrated into the commanded frame
//!    or joints while it does ([`commander`]),
//! 4. publishes the robot state, the link diagnostics and the joints ([`report`]).
//!
//! The answer goes out before anything is published, so the controller's wake-up never adds
//! to the KRC's latency. The command computed from state `k` arrives during cycle `k` and is
//! applied in cycle `k + 1`, fresh by the gate's rule. A driver that loses its controller
//! keeps answering with a hold, so the robot stays controlled and still.

pub mod commander;
pub mod config;
pub mod handshake;
pub mod link;
pub mod motion;
pub mod report;

use std::net::SocketAddr;
use std::time::{Duration, Instant};

use anyhow::Result;
use iceoryx2::node::Node;
use runtime::clock::now_ns;
use runtime::fri_timing::{Log, RemoteCycle};
use runtime::gate::{Admitted, CommandGate};
use runtime::ipc::{Inbox, Outbox, Service, TopicKind};
use runtime::plant::{idle, last_held, robot_state, PlantLoop};
use runtime::{signals, ClockMode};
use shared_types::{
    status, JointState, LinkDiagnostics, RobotState, Topics, Twist, TwistCommand, Wrench,
};

use crate::protocol::{describe_fault_code, quality_name};

pub use config::{
    CartImpedance, CartMirror, DriverArgs, DriverOptions, KrcWrenchFrame, Mode, MotionLimits,
    TauZSource, Timeouts,
};
pub use handshake::{LinkFault, Phase};

use commander::Commander;
use handshake::{Event, Handshake, HandshakeTimeouts};
use link::{Link, Received};
use report::{answer_missed, joint_state, link_diagnostics, measure, LinkCounts, WrenchReading};

/// After a failure, how long the driver keeps answering (start request lowered, setpoint
/// mirrored) before it exits: long enough for the KRL program to see the acknowledgement and
/// for every subscriber to see the diagnostics that name the fault.
const FAILURE_GRACE: Duration = Duration::from_millis(200);

/// While stopping, how long a silent KRC is waited for (at least three of its cycles).
const STOPPING_SILENCE: Duration = Duration::from_millis(100);

/// What a run did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DriverSummary {
    /// Measurements answered.
    pub cycles: u64,
    /// Of those, cycles in command mode.
    pub commanded_cycles: u64,
    /// Datagrams refused as malformed.
    pub malformed: u64,
    /// Datagrams from hosts other than the KRC, dropped unanswered.
    pub foreign: u64,
    /// Measurements passed over unanswered because a newer one was already waiting (the
    /// driver had fallen behind; the KRC had closed their cycles).
    pub skipped: u64,
    /// Cycles held for want of a fresh command.
    pub missed: u64,
    /// Commands clamped.
    pub clamped: u64,
    /// Commands rejected.
    pub rejected: u64,
}

/// A driver with its FRI port bound, ready to run.
#[derive(Debug)]
pub struct Driver {
    options: DriverOptions,
    link: Link,
}

impl Driver {
    /// Checks the options and binds the FRI port.
    pub fn bind(options: DriverOptions) -> Result<Self> {
        options.validate()?;
        let link = Link::bind(options.bind, options.wait, options.krc)?;
        Ok(Driver { options, link })
    }

    /// The bound FRI address (with the port picked, if 0 was asked for).
    pub fn local_addr(&self) -> Result<SocketAddr> {
        self.link.local_addr()
    }

    /// Runs until `stop` returns true and the KRC is back in monitor mode (`Ok`), or until
    /// the link fails (`Err`, naming why).
    pub fn run(self, stop: &dyn Fn() -> bool) -> Result<DriverSummary> {
        runtime::plant::run(Loop::open(self, stop)?)
    }
}

/// The driver's state between measurements.
struct Loop<'a> {
    /// Kept for the ports' lifetime: the node is what other processes see as alive.
    _node: Node<Service>,
    options: DriverOptions,
    link: Link,
    /// The bound FRI address.
    addr: SocketAddr,
    /// Whether a stop is requested.
    stop: &'a dyn Fn() -> bool,
    /// When the last measurement came.
    last_msr: Option<Instant>,
    states: Outbox<RobotState>,
    diagnostics: Outbox<LinkDiagnostics>,
    joints: Outbox<JointState>,
    commands: Inbox<TwistCommand>,
    handshake: Handshake,
    gate: CommandGate,
    commander: Commander,
    reading: WrenchReading,
    newest: Option<TwistCommand>,
    last: Admitted,
    last_state: Option<RobotState>,
    last_fallback: u32,
    /// The KRC's missed-answer counter in the last measurement.
    last_miss_counter: Option<u32>,
    failed_at: Option<Instant>,
    /// The KRC's cycle, as the last measurement announced it, s.
    cycle_s: Option<f64>,
    /// When the first measurement came: time 0 of the published stamps.
    first_msr_at: Option<Instant>,
    summary: DriverSummary,
    started: Instant,
    /// Every cycle's timestamps, with `--timing`.
    timing: Option<Log<RemoteCycle>>,
}

impl<'a> Loop<'a> {
    fn open(driver: Driver, stop: &'a dyn Fn() -> bool) -> Result<Self> {
        let Driver { options, link } = driver;
        let timing = options
            .timing
            .as_ref()
            .map(|(_, cycles)| Log::with_capacity(*cycles));
        let addr = link.local_addr()?;
        let topics = Topics::new(&options.instance);
        let node = runtime::ipc::node("fri-driver", &options.instance)?;
        let states = Outbox::open(&node, &topics.robot_state(), TopicKind::Cyclic)?;
        let diagnostics = Outbox::open(&node, &topics.link_diagnostics(), TopicKind::Cyclic)?;
        let joints = Outbox::open(&node, &topics.joint_state(), TopicKind::Cyclic)?;
        let commands = Inbox::open(&node, &topics.twist_command(), TopicKind::Cyclic)?;
        let handshake = Handshake::new(
            options.mode.strategy(),
            HandshakeTimeouts {
                command: options.timeouts.command,
                stop: options.timeouts.stop,
            },
        );
        tracing::info!(
            instance = %options.instance,
            "FRI driver listening on {addr}, {} mode",
            options.mode.name()
        );
        Ok(Loop {
            gate: CommandGate::new(options.gate),
            commander: Commander::new(
                options.mode,
                options.mounting,
                options.impedance,
                options.motion,
                options.cart_mirror,
                options.protective.clone(),
            ),
            reading: WrenchReading {
                frame: options.krc_wrench_frame,
                tau_z: options.tau_z_source,
            },
            _node: node,
            options,
            link,
            addr,
            stop,
            last_msr: None,
            states,
            diagnostics,
            joints,
            commands,
            handshake,
            newest: None,
            last: idle(),
            last_state: None,
            last_fallback: 0,
            last_miss_counter: None,
            failed_at: None,
            cycle_s: None,
            first_msr_at: None,
            summary: DriverSummary::default(),
            started: Instant::now(),
            timing,
        })
    }

    /// No measurement for a short while: stop, fail, or keep waiting.
    fn on_silence(&mut self, stopping: bool) -> Option<Result<()>> {
        let addr = self.addr;
        // A late subscriber gets the newest state on the refresh, even while the robot is quiet.
        if let Err(e) = self.states.refresh() {
            return Some(Err(e));
        }
        let timeouts = self.options.timeouts;
        match self.last_msr {
            None if stopping => Some(Ok(())),
            None if self.started.elapsed() > timeouts.first_measurement => {
                let seconds = timeouts.first_measurement.as_secs_f64();
                // Datagrams that came and were refused say more than silence does: something
                // sends to the port, but not FRI 1.x measurements as this driver reads them.
                Some(Err(match self.link.last_refused() {
                    Some((from, why)) => anyhow::anyhow!(
                        "no valid FRI measurement on {addr} within {seconds:.1} s: {} \
                         datagram(s) arrived and were refused, the latest from {from}: {why} \
                         (is the sender a KRC running FRI 1.x with the KRL program's \
                         settings?)",
                        self.link.malformed()
                    ),
                    None => anyhow::anyhow!(
                        "no FRI measurement on {addr} within {seconds:.1} s: is the KRL \
                         program running (friOpen), and does the KRC's FRI configuration send \
                         to this computer's address and port {}?",
                        addr.port()
                    ),
                }))
            }
            None => None,
            // Once stopping, a silent KRC is one that was stopped too (a launcher stops all its
            // services at once): there is nothing left to wait for.
            Some(at)
                if (stopping || self.handshake.finished())
                    && at.elapsed() > self.stopping_silence() =>
            {
                tracing::info!(
                    "the KRC fell silent ({} ms) while stopping",
                    at.elapsed().as_millis()
                );
                Some(self.outcome().unwrap_or(Ok(())))
            }
            Some(at) if at.elapsed() > timeouts.link => {
                let silent_ms = at.elapsed().as_millis();
                Some(Err(anyhow::anyhow!(
                    "FRI measurements stopped: none for {silent_ms} ms (link timeout {} ms); \
                     the KRC or the network is down, or the KRL program closed FRI",
                    timeouts.link.as_millis()
                )))
            }
            Some(_) => None,
        }
    }

    /// One measurement: handshake, command, answer, publish.
    fn answer(&mut self, received: &Received, stopping: bool) -> Result<()> {
        let msr = &received.msr;
        self.cycle_s = commander::cycle_time(msr).or(self.cycle_s);
        // Plant time starts with the first measurement, as the simulated plant's at cycle 0.
        let first = *self.first_msr_at.get_or_insert(received.at);
        let elapsed = received.at.saturating_duration_since(first);
        let now_s = elapsed.as_secs_f64();
        let stamp_ns = u64::try_from(elapsed.as_nanos()).unwrap_or(u64::MAX);
        if let Some(event) = self.handshake.step(msr, now_s, stopping) {
            self.log(event, msr);
        }
        self.handshake
            .motion_at_rest(self.commander.twist() == motion::TcpTwist::zero());
        let seq = self.summary.cycles;
        let read_ns = now_ns();
        if let Some(command) = self.commands.latest()? {
            if let Some(log) = self.timing.as_mut() {
                note_command(log, &command, read_ns);
            }
            self.newest = Some(command);
        }
        let measured = measure(msr, &self.options.mounting, &self.reading);
        // The state reports what moved the robot into this measurement: last cycle's decision.
        let base_rotation = self.options.mounting.base_in_world.rotation;
        let twist_in_world = self.commander.twist().rotated(&base_rotation);
        let reading = measured.reading(&twist_in_world);
        self.commander.protection_mut().check_wrench(&Wrench {
            force: reading.force.into(),
            torque: reading.torque.into(),
        });
        let mut state = robot_state(
            seq,
            stamp_ns,
            &reading,
            &self.last,
            &self.gate,
            self.commander.protection(),
            0,
        );
        if answer_missed(self.last_miss_counter, msr) {
            state.status |= status::ANSWER_MISSED;
        }
        self.last_miss_counter = Some(msr.intf.stat.miss_counter);
        let (cmd, admitted) = self.commander.next(
            msr,
            &measured,
            &self.handshake,
            self.newest.as_ref(),
            seq,
            &mut self.gate,
        );
        let commanded_tcp = self.commanded_tcp(&cmd);
        self.link.answer(msr, received.from, cmd)?;
        let answered_ns = now_ns();
        state.sent_ns = now_ns();
        self.states.send(state)?;
        if let Some(record) = self.timing.as_mut().and_then(|log| log.at(seq as usize)) {
            *record = RemoteCycle {
                msr_seq: u64::from(msr.header.send_seq_count),
                received_ns: received.at_ns,
                answered_ns,
                published_ns: state.sent_ns,
                read_ns,
                ..*record
            };
        }
        let counts = LinkCounts {
            malformed: self.link.malformed(),
            foreign: self.link.foreign(),
            commands_missed: self.gate.missed,
            last_fallback: self.last_fallback,
        };
        self.diagnostics.send(link_diagnostics(
            seq,
            stamp_ns,
            msr,
            &counts,
            &commanded_tcp,
        ))?;
        self.joints.send(joint_state(seq, stamp_ns, msr))?;
        if self.handshake.commanding() {
            self.summary.commanded_cycles += 1;
        }
        self.last = admitted;
        self.last_state = Some(state);
        self.summary.cycles += 1;
        Ok(())
    }

    /// The TCP `cmd` asks for, in the world frame: the commander's integrated (or, in joint
    /// mode, desired) TCP while commanding, the TCP of the mirrored frame otherwise.
    fn commanded_tcp(&self, cmd: &crate::codec::Cmd) -> nalgebra::Isometry3<f64> {
        let mounting = &self.options.mounting;
        match self.commander.tcp_command() {
            Some(tcp_in_base) => mounting.base_in_world * tcp_in_base,
            None => mounting.tcp_in_world(&cmd.cart_frame()),
        }
    }

    fn log(&mut self, event: Event, msr: &crate::codec::Msr) {
        match event {
            Event::AcknowledgingFault(code) => tracing::warn!(
                "a KRC fault is pending from an earlier run: {} (fault {code}); acknowledging \
                 it before requesting the start",
                describe_fault_code(code)
            ),
            Event::Requesting => tracing::info!("KRC fault cleared; requesting the start"),
            Event::Commanding(waited_s) => tracing::info!(
                "KRC in command mode ({}) after {waited_s:.2} s, quality {}",
                self.options.mode.name(),
                quality_name(msr.intf.quality)
            ),
            Event::Stopping => {
                tracing::info!("stop requested: asking the KRC to leave command mode")
            }
            Event::Stopped => tracing::info!("KRC in monitor mode"),
            Event::StopTimedOut => tracing::warn!(
                "KRC still in command mode {:.1} s after the stop request; stopping anyway",
                self.options.timeouts.stop.as_secs_f64()
            ),
            Event::Failed(fault) => {
                tracing::error!(
                    "{fault}; answering with the start request lowered for {} ms, then exiting",
                    FAILURE_GRACE.as_millis()
                );
                let code = fault.fallback_code();
                if code != 0 {
                    self.last_fallback = code;
                }
                self.failed_at = Some(Instant::now());
            }
        }
    }

    /// How long a KRC that falls silent while stopping is waited for.
    fn stopping_silence(&self) -> Duration {
        let cycles = Duration::from_secs_f64(3.0 * self.cycle_s.unwrap_or(0.0));
        STOPPING_SILENCE.max(cycles)
    }

    /// How the handshake ended, once it has.
    fn outcome(&self) -> Option<Result<()>> {
        match self.handshake.phase() {
            Phase::Stopped => Some(Ok(())),
            Phase::Failed(fault) => Some(Err(anyhow::Error::new(fault))),
            _ => None,
        }
    }

    /// Whether to leave the loop now, and how.
    fn finished(&self) -> Option<Result<()>> {
        match self.handshake.phase() {
            Phase::Stopped => Some(Ok(())),
            Phase::Failed(_) if self.failed_at.is_some_and(|t| t.elapsed() >= FAILURE_GRACE) => {
                self.outcome()
            }
            _ => None,
        }
    }

    /// Tells the others that this was the last state, held still.
    fn publish_last_state(&mut self) {
        if let Some(state) = self.last_state {
            // A new cycle's state; its twist is the commanded one, and nothing is commanded
            // any more.
            let last = RobotState {
                seq: state.seq + 1,
                tcp_twist: Twist::default(),
                ..last_held(state)
            };
            if let Err(e) = self.states.send(last) {
                tracing::warn!("cannot publish the last state: {e:#}");
            }
        }
    }
}

impl PlantLoop for Loop<'_> {
    /// How the handshake ended.
    type Exit = Result<()>;
    type Summary = DriverSummary;

    /// Waits for the next measurement and answers it, or handles the silence.
    fn cycle(&mut self) -> Result<Option<Result<()>>> {
        let stopping = (self.stop)();
        let Some(received) = self.link.receive()? else {
            return Ok(self.on_silence(stopping));
        };
        self.last_msr = Some(received.at);
        self.answer(&received, stopping)?;
        Ok(self.finished())
    }

    fn shutdown(mut self, outcome: Result<()>) -> Result<DriverSummary> {
        self.publish_last_state();
        // Written however the run ended: a bench stops the driver once its KRC fell silent.
        if let (Some(log), Some((path, _))) = (&self.timing, &self.options.timing) {
            if let Err(e) = log.write(path) {
                tracing::error!("{e:#}");
            }
        }
        self.summary.malformed = self.link.malformed();
        self.summary.foreign = self.link.foreign();
        self.summary.skipped = self.link.skipped();
        self.summary.missed = self.gate.missed;
        self.summary.clamped = self.gate.clamped;
        self.summary.rejected = self.gate.rejected;
        tracing::info!(summary = ?self.summary, "FRI driver stopped");
        outcome.map(|()| self.summary)
    }
}

/// Notes in the timing log the controller's command read at `read_ns`: its stamps go to the
/// record of the state it answers (only the first read of each counts).
fn note_command(log: &mut Log<RemoteCycle>, command: &TwistCommand, read_ns: u64) {
    let index = usize::try_from(command.answers_state).unwrap_or(usize::MAX);
    if let Some(record) = log.existing(index) {
        if record.command_read_ns == 0 {
            record.state_received_ns = command.state_received_ns;
            record.command_sent_ns = command.sent_ns;
            record.command_read_ns = read_ns;
        }
    }
}

/// The driver process: start-up, then the loop until a termination signal (with the KRC
/// back in monitor mode) or a link failure.
pub fn main_with(args: DriverArgs) -> Result<()> {
    let started = runtime::service::start("fri-driver", &args.service)?;
    if args.service.clock == ClockMode::Lockstep {
        tracing::warn!(
            "the FRI driver runs on the KRC's clock: --clock lockstep has no effect on it \
             (run the stack with --clock realtime)"
        );
    }
    let options = DriverOptions::from_args(&args, &started.task.task.limits)?;
    if options.wait == link::Wait::Spin {
        if args.service.cpu.is_none() {
            tracing::warn!("--wait spin without --cpu: the driver spins on a shared CPU");
        }
        if args.service.rt_priority > 0 && args.service.clock == ClockMode::Realtime {
            tracing::warn!(
                "--wait spin under SCHED_FIFO: the kernel throttles real-time tasks that never \
                 sleep (sched_rt_runtime_us); spin at normal priority on an isolated CPU"
            );
        }
    }
    Driver::bind(options)?.run(&signals::stop_requested)?;
    Ok(())
}
