//! Health watching: what the supervisor checks between action reports, and the faults it
//! names. Nothing here is on the 1 kHz path; the plant holds still by itself long before any
//! of these limits is reached.

use std::fmt;
use std::time::{Duration, Instant};

use anyhow::Result;
use runtime::ipc::{liveness, Inbox, Liveness};
use runtime::ClockMode;
use shared_types::{
    status, LinkDiagnostics, ObjectPoses, ProtectiveStop, RobotState, TwistCommand,
};

/// A reason to stop the task.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// A service process exited.
    Exited {
        /// Which service.
        service: &'static str,
        /// How, as the OS put it.
        status: String,
    },
    /// iceoryx2 reports the service's node dead (its process died without cleaning up).
    NodeDead {
        /// Which service.
        service: &'static str,
    },
    /// A start-up step did not happen within its bound.
    StartTimedOut {
        /// Which step.
        step: StartStep,
        /// Its bound, s.
        seconds: f64,
    },
    /// The plant published no new state for this long.
    PlantSilent {
        /// How long, ms.
        millis: u128,
    },
    /// The plant waits for the controller's answer to its newest state (lockstep), and has
    /// for this long.
    ControllerStalled {
        /// The state waiting for its answer.
        state: u64,
        /// How long, ms.
        millis: u128,
    },
    /// The controller's newest command answers a state this many cycles old.
    ControllerLagging {
        /// Cycles between the newest state and the state the newest command answers.
        cycles: u64,
    },
    /// The plant rejected invalid commands (non-finite values, unknown frames).
    CommandsRejected {
        /// How many so far.
        count: u64,
    },
    /// The plant stopped on a protective limit of the robot file and holds still.
    ProtectiveStop(ProtectiveStop),
    /// The task's plant-time budget is spent.
    TaskTimeout {
        /// s.
        seconds: f64,
    },
    /// An operator outside the stack asked it to hold (a ROS 2 stop): the task ends with the
    /// robot held.
    OperatorStop {
        /// Where the request came from.
        source: String,
        /// The newest state the bridge had seen when it came.
        state: u64,
    },
    /// A termination signal reached the supervisor.
    Interrupted {
        /// The signal number.
        signal: i32,
    },
}

impl fmt::Display for Fault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Fault::Exited { service, status } => write!(f, "the {service} exited unexpectedly ({status})"),
            Fault::NodeDead { service } => write!(f, "the {service}'s iceoryx2 node is dead (its process died)"),
            Fault::StartTimedOut { step: StartStep::FirstState, seconds } => {
                write!(f, "the plant published no first state within {seconds} s of its launch")
            }
            Fault::StartTimedOut { step: StartStep::FirstCommand, seconds } => write!(
                f,
                "the controller sent no command within {seconds} s of the plant's first state"
            ),
            Fault::PlantSilent { millis } => write!(f, "the plant published no new state for {millis} ms"),
            Fault::ControllerStalled { state, millis } => write!(
                f,
                "the controller has not answered the plant's state {state} for {millis} ms"
            ),
            Fault::ControllerLagging { cycles } => {
                write!(f, "the controller has not answered the plant for {cycles} cycles")
            }
            Fault::CommandsRejected { count } => write!(
                f,
                "the plant rejected {count} invalid twist command(s) (non-finite value or unknown frame; the plant's log names the field)"
            ),
            Fault::ProtectiveStop(stop) => write!(f, "protective stop: {stop}"),
            Fault::TaskTimeout { seconds } => write!(f, "task timeout of {seconds} s (plant time) passed"),
            Fault::OperatorStop { source, state } => write!(
                f,
                "stopped on an operator request ({source}) received at state {state}: robot held"
            ),
            Fault::Interrupted { signal } => write!(f, "interrupted by signal {signal}"),
        }
    }
}

/// The steps of a start that the watch times, each with its own bound (the recorder's, which
/// comes before the plant, is timed where it is waited for).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StartStep {
    /// The plant's first state, after its launch.
    FirstState,
    /// The controller's first command, after the first state.
    FirstCommand,
}

/// How long each start-up step may take unless the user says otherwise.
pub const DEFAULT_START_STEP: Duration = Duration::from_secs(10);

/// Limits of the watch, per clock mode.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// Longest silence of the state stream.
    pub state_silence: Duration,
    /// Longest wait for each start-up step: the plant's first state after its launch (the
    /// physics world, memory locking, an FRI link's first measurement are no cycle), and the
    /// controller's first command after that state.
    pub start_step: Duration,
    /// Largest lag of the command stream behind the state stream, cycles.
    pub command_lag: u64,
    /// How often the node registry is consulted (it costs a directory listing).
    pub liveness_period: Duration,
}

impl Limits {
    /// Defaults: realtime publishes every millisecond, so 200 ms of silence or 100 cycles of
    /// lag are faults. The plant holds by itself 3 cycles after the last command, so the lag
    /// limit only decides when a silent controller is called dead: 100 ms is far beyond any
    /// healthy answer and beyond the stalls a shared virtual machine shows (up to 63 ms
    /// measured by `supervisor bench`), which must not end a task. A lockstep plant may stand
    /// still while the controller waits for an action, and only falls behind at all when the
    /// controller stopped answering.
    pub fn for_clock(clock: ClockMode) -> Self {
        match clock {
            ClockMode::Realtime => Self {
                state_silence: Duration::from_millis(200),
                start_step: DEFAULT_START_STEP,
                command_lag: 100,
                liveness_period: Duration::from_millis(100),
            },
            ClockMode::Lockstep => Self {
                state_silence: Duration::from_secs(10),
                start_step: DEFAULT_START_STEP,
                command_lag: 20,
                liveness_period: Duration::from_millis(100),
            },
        }
    }
}

/// The streams the supervisor watches and what it saw last.
pub struct Watch {
    states: Inbox<RobotState>,
    commands: Inbox<TwistCommand>,
    truth: Inbox<ObjectPoses>,
    link: Inbox<LinkDiagnostics>,
    instance: String,
    limits: Limits,
    /// The newest state.
    pub last_state: Option<RobotState>,
    /// The newest ground truth.
    pub last_truth: Option<ObjectPoses>,
    /// The newest link diagnostics (hardware driver only).
    pub last_link: Option<LinkDiagnostics>,
    /// The newest twist command.
    pub last_command: Option<TwistCommand>,
    last_change: Instant,
    last_liveness: Instant,
    /// When the plant was launched: its first state is due within a start step of it.
    armed_at: Instant,
    /// When the first state came: the controller's first command is due within a start step.
    first_state_at: Option<Instant>,
    /// The first state's sequence number.
    first_seq: Option<u64>,
}

impl Watch {
    /// Watch the given streams of `instance`.
    pub fn new(
        states: Inbox<RobotState>,
        commands: Inbox<TwistCommand>,
        truth: Inbox<ObjectPoses>,
        link: Inbox<LinkDiagnostics>,
        instance: &str,
        limits: Limits,
    ) -> Self {
        Self {
            states,
            commands,
            truth,
            link,
            instance: instance.to_string(),
            limits,
            last_state: None,
            last_truth: None,
            last_link: None,
            last_command: None,
            last_change: Instant::now(),
            last_liveness: Instant::now(),
            armed_at: Instant::now(),
            first_state_at: None,
            first_seq: None,
        }
    }

    /// Bound each start-up step by `bound` instead of the clock's default.
    pub fn set_start_step(&mut self, bound: Duration) {
        self.limits.start_step = bound;
    }

    /// Start the wait for the plant's first state: called when the plant is launched, so that
    /// the services started before it (the recorder) do not spend its time.
    pub fn arm(&mut self) {
        self.armed_at = Instant::now();
    }

    /// Read the newest samples.
    pub fn poll(&mut self) -> Result<()> {
        if let Some(state) = self.states.latest()? {
            if self.last_state.is_none_or(|s| s.seq != state.seq) {
                self.last_change = Instant::now();
            }
            self.first_state_at.get_or_insert_with(Instant::now);
            self.first_seq.get_or_insert(state.seq);
            self.last_state = Some(state);
        }
        if let Some(command) = self.commands.latest()? {
            self.last_command = Some(command);
        }
        if let Some(truth) = self.truth.latest()? {
            self.last_truth = Some(truth);
        }
        if let Some(link) = self.link.latest()? {
            self.last_link = Some(link);
        }
        Ok(())
    }

    /// Wall time per cycle from the first state seen to the newest, µs: the loop's own pace,
    /// without the start-up and the shutdown around it. None before two states.
    pub fn wall_per_cycle_us(&self) -> Option<f64> {
        let (first_at, first_seq, last) = (self.first_state_at?, self.first_seq?, self.last_state?);
        let cycles = last.seq.checked_sub(first_seq).filter(|&c| c > 0)?;
        Some(self.last_change.duration_since(first_at).as_secs_f64() * 1e6 / cycles as f64)
    }

    /// Plant time of the newest state, s.
    pub fn plant_time(&self) -> f64 {
        self.last_state.map_or(0.0, |s| s.stamp_ns as f64 * 1e-9)
    }

    /// Check the streams (and, now and then, the node registry). `services` are the names
    /// whose nodes must be alive.
    pub fn check(&mut self, services: &[&'static str]) -> Result<Option<Fault>> {
        self.poll()?;
        let start_step = self.limits.start_step;
        let Some(first_state_at) = self.first_state_at else {
            if self.armed_at.elapsed() > start_step {
                return Ok(Some(Fault::StartTimedOut {
                    step: StartStep::FirstState,
                    seconds: start_step.as_secs_f64(),
                }));
            }
            return self.check_liveness(services);
        };
        if self.last_command.is_none() && first_state_at.elapsed() > start_step {
            return Ok(Some(Fault::StartTimedOut {
                step: StartStep::FirstCommand,
                seconds: start_step.as_secs_f64(),
            }));
        }
        let silence = self.last_change.elapsed();
        if silence > self.limits.state_silence {
            // A lockstep plant stands still while its newest state waits for an answer: then
            // the silence is the controller's.
            if let (Some(state), Some(command)) = (self.last_state, self.last_command) {
                if command.answers_state < state.seq {
                    return Ok(Some(Fault::ControllerStalled {
                        state: state.seq,
                        millis: silence.as_millis(),
                    }));
                }
            }
            return Ok(Some(Fault::PlantSilent {
                millis: silence.as_millis(),
            }));
        }
        // Latched by the plant: every state after the stop carries it.
        if let Some(state) = self
            .last_state
            .filter(|s| s.status & status::PROTECTIVE_STOP != 0)
        {
            return Ok(Some(Fault::ProtectiveStop(state.protective_stop)));
        }
        if let (Some(state), Some(command)) = (self.last_state, self.last_command) {
            let lag = state.seq.saturating_sub(command.answers_state);
            if lag > self.limits.command_lag {
                return Ok(Some(Fault::ControllerLagging { cycles: lag }));
            }
            if state.commands_rejected > 0 {
                return Ok(Some(Fault::CommandsRejected {
                    count: state.commands_rejected,
                }));
            }
        }
        self.check_liveness(services)
    }

    /// Now and then: is every one of `services`' nodes alive?
    fn check_liveness(&mut self, services: &[&'static str]) -> Result<Option<Fault>> {
        if self.last_liveness.elapsed() >= self.limits.liveness_period {
            self.last_liveness = Instant::now();
            for service in services {
                if liveness(service, &self.instance)? == Liveness::Dead {
                    return Ok(Some(Fault::NodeDead { service }));
                }
            }
        }
        Ok(None)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::node::Node;

    #[test]
    fn faults_name_the_service_and_the_cause() {
        let f = Fault::Exited {
            service: "controller",
            status: "signal: 9 (SIGKILL)".into(),
        };
        assert_eq!(
            f.to_string(),
            "the controller exited unexpectedly (signal: 9 (SIGKILL))"
        );
        assert!(Fault::ControllerLagging { cycles: 25 }
            .to_string()
            .contains("25 cycles"));
        assert!(Fault::NodeDead { service: "plant" }
            .to_string()
            .contains("plant"));
    }

    #[test]
    fn a_start_step_that_runs_out_names_itself_and_its_bound() {
        let state = Fault::StartTimedOut {
            step: StartStep::FirstState,
            seconds: 2.5,
        };
        assert_eq!(
            state.to_string(),
            "the plant published no first state within 2.5 s of its launch"
        );
        let command = Fault::StartTimedOut {
            step: StartStep::FirstCommand,
            seconds: 10.0,
        };
        assert_eq!(
            command.to_string(),
            "the controller sent no command within 10 s of the plant's first state"
        );
    }

    /// A watch on a fresh instance whose plant never publishes, with start steps of `bound`.
    fn silent_watch(tag: &str, bound: Duration) -> (Node<runtime::ipc::Service>, Watch) {
        use runtime::ipc::TopicKind;
        let instance = format!("health-{tag}-{}", std::process::id());
        let topics = shared_types::Topics::new(&instance);
        let node = runtime::ipc::node("watch", &instance).unwrap();
        let mut watch = Watch::new(
            Inbox::open(&node, &topics.robot_state(), TopicKind::Cyclic).unwrap(),
            Inbox::open(&node, &topics.twist_command(), TopicKind::Cyclic).unwrap(),
            Inbox::open(&node, &topics.object_poses(), TopicKind::Cyclic).unwrap(),
            Inbox::open(&node, &topics.link_diagnostics(), TopicKind::Cyclic).unwrap(),
            &instance,
            Limits::for_clock(ClockMode::Realtime),
        );
        watch.set_start_step(bound);
        (node, watch)
    }

    #[test]
    fn the_first_state_is_due_a_start_step_after_the_plant_is_launched_not_before() {
        let bound = Duration::from_millis(300);
        let (_node, mut watch) = silent_watch("armed", bound);
        // Whatever came before the plant's launch (a slow recorder) spends none of its time.
        std::thread::sleep(Duration::from_millis(400));
        watch.arm();
        assert_eq!(watch.check(&[]).unwrap(), None);
        std::thread::sleep(Duration::from_millis(400));
        assert_eq!(
            watch.check(&[]).unwrap(),
            Some(Fault::StartTimedOut {
                step: StartStep::FirstState,
                seconds: 0.3
            })
        );
    }

    #[test]
    fn realtime_limits_are_tighter_than_lockstep() {
        let rt = Limits::for_clock(ClockMode::Realtime);
        let ls = Limits::for_clock(ClockMode::Lockstep);
        assert!(rt.state_silence < ls.state_silence);
    }
}
