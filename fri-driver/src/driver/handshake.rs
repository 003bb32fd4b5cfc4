//! The driver's side of the start/stop handshake with the KRL program (defined in
//! [`crate::protocol`]), as a state machine stepped once per measurement.
//!
//! Every wait is bounded, and every way of not getting (or losing) command mode ends in a
//! [`LinkFault`] whose message says what the KRC reported.

use std::time::Duration;

use thiserror::Error;

use crate::codec::{InterfaceState, Msr, Quality};
use crate::protocol::{describe_fault_code, fault, quality_name, Grant, Request, Strategy};

/// Where the handshake is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Phase {
    /// A fault is pending on the KRC (from an earlier run): the start request is held low
    /// until the KRL program clears it.
    Acknowledging,
    /// Start requested, waiting for the grant.
    Requesting,
    /// The KRC executes the commands.
    Commanding,
    /// Stop requested: the motion comes to rest, then the start request is lowered and the
    /// driver waits for monitor mode.
    Stopping,
    /// Back in monitor mode after a stop request.
    Stopped,
    /// The KRC refused or left command mode, or a wait timed out.
    Failed(LinkFault),
}

/// Why the driver cannot (or can no longer) command the robot.
#[derive(Debug, Clone, Copy, PartialEq, Error)]
pub enum LinkFault {
    /// Command mode was not granted in time.
    #[error(
        "KRC never reached command mode within {waited_s:.1} s: quality {}, answer rate {answer_rate:.2}{}",
        quality_summary(*best_quality, *quality),
        grant_hint(*best_quality)
    )]
    NeverCommanded {
        /// How long the driver waited, s.
        waited_s: f64,
        /// Best quality seen while waiting.
        best_quality: Quality,
        /// Quality at the end.
        quality: Quality,
        /// Answer rate at the end.
        answer_rate: f32,
    },
    /// The start request was answered with a fault.
    #[error("KRC refused the start: {} (fault {code})", describe_fault_code(*code))]
    StartRefused {
        /// Fault code.
        code: u16,
    },
    /// The KRC granted another strategy than the one requested.
    #[error("KRC granted control strategy {granted}, but {requested} was requested")]
    WrongStrategy {
        /// Requested KRL strategy number.
        requested: i32,
        /// Granted KRL strategy number.
        granted: i32,
    },
    /// The KRC fell back to monitor mode while commanding.
    #[error(
        "KRC left command mode: {} (fault {code}); quality {}, answer rate {answer_rate:.2}, {misses} missed answers in total",
        describe_fault_code(*code),
        quality_name(*quality)
    )]
    LeftCommandMode {
        /// Fault code (see [`describe_fault_code`]).
        code: u16,
        /// Quality reported with the fallback.
        quality: Quality,
        /// Answer rate reported with the fallback.
        answer_rate: f32,
        /// Missed answers since the interface opened.
        misses: u32,
    },
    /// A pending fault was not cleared in time.
    #[error(
        "KRC fault {code} ({}) still pending after {waited_s:.1} s of acknowledging it",
        describe_fault_code(*code)
    )]
    FaultNotCleared {
        /// Fault code.
        code: u16,
        /// How long the driver waited, s.
        waited_s: f64,
    },
}

impl LinkFault {
    /// The code published in `LinkDiagnostics::last_fallback` (0 when the KRC never left
    /// command mode).
    pub fn fallback_code(&self) -> u32 {
        match *self {
            LinkFault::LeftCommandMode { code, .. } => u32::from(code),
            _ => 0,
        }
    }
}

fn quality_summary(best: Quality, now: Quality) -> String {
    if best == now {
        format!("stayed {}", quality_name(now))
    } else {
        format!(
            "reached {} at best, {} at the end",
            quality_name(best),
            quality_name(now)
        )
    }
}

fn grant_hint(best: Quality) -> &'static str {
    if best >= Quality::Ok {
        " (the link was good enough: is the KRL program pushstack_fri running its loop?)"
    } else {
        ""
    }
}

/// What happened in a step, for the log.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// A fault from before this run is pending; the driver acknowledges it.
    AcknowledgingFault(u16),
    /// The pending fault is cleared; the start is requested.
    Requesting,
    /// Command mode granted after this long, s.
    Commanding(f64),
    /// A stop was requested.
    Stopping,
    /// The KRC is back in monitor mode after the stop request.
    Stopped,
    /// The KRC did not return to monitor mode in time after the stop request.
    StopTimedOut,
    /// The handshake failed.
    Failed(LinkFault),
}

/// The handshake state.
#[derive(Debug, Clone)]
pub struct Handshake {
    strategy: i32,
    timeouts: HandshakeTimeouts,
    phase: Phase,
    since_s: f64,
    best_quality: Quality,
    /// While stopping: the motion is at rest, the start request is lowered.
    released: bool,
}

/// The bounds of the handshake's waits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HandshakeTimeouts {
    /// For the grant (and for a pending fault to clear).
    pub command: Duration,
    /// For monitor mode after a stop request.
    pub stop: Duration,
}

fn is_commanding(msr: &Msr, grant: &Grant) -> bool {
    msr.intf.state == InterfaceState::Command && grant.started
}

impl Handshake {
    /// A handshake that will request `strategy`.
    pub fn new(strategy: Strategy, timeouts: HandshakeTimeouts) -> Self {
        Handshake {
            strategy: strategy.krl_number(),
            timeouts,
            phase: Phase::Requesting,
            since_s: f64::NAN,
            best_quality: Quality::Unacceptable,
            released: false,
        }
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// Whether the KRC executes the driver's commands (also while a stop is pending).
    pub fn commanding(&self) -> bool {
        matches!(self.phase, Phase::Commanding | Phase::Stopping)
    }

    /// Whether the motion must come to rest: a stop is pending.
    pub fn holding(&self) -> bool {
        self.phase != Phase::Commanding
    }

    /// Whether the handshake is over (stopped or failed).
    pub fn finished(&self) -> bool {
        matches!(self.phase, Phase::Stopped | Phase::Failed(_))
    }

    /// The request to send with the next command.
    pub fn request(&self) -> Request {
        let start = match self.phase {
            Phase::Requesting | Phase::Commanding => true,
            // Leaving command mode while moving would stop the setpoint dead.
            Phase::Stopping => !self.released,
            Phase::Acknowledging | Phase::Stopped | Phase::Failed(_) => false,
        };
        Request {
            strategy: self.strategy,
            start,
        }
    }

    /// Tells the handshake whether the commanded motion is at rest; once it is while stopping,
    /// the start request is lowered.
    pub fn motion_at_rest(&mut self, at_rest: bool) {
        if self.phase == Phase::Stopping && at_rest {
            self.released = true;
        }
    }

    fn enter(&mut self, phase: Phase, now_s: f64) {
        self.phase = phase;
        self.since_s = now_s;
    }

    fn waited(&self, now_s: f64) -> f64 {
        now_s - self.since_s
    }

    fn fail(&mut self, fault: LinkFault, now_s: f64) -> Option<Event> {
        self.enter(Phase::Failed(fault), now_s);
        Some(Event::Failed(fault))
    }

    /// Takes in one measurement at driver time `now_s` (s, non-decreasing). `stop` asks the
    /// KRC to leave command mode. Returns what changed, if anything.
    pub fn step(&mut self, msr: &Msr, now_s: f64, stop: bool) -> Option<Event> {
        let grant = Grant::read(&msr.krl);
        if self.since_s.is_nan() {
            // The first measurement decides where to begin.
            self.since_s = now_s;
            if grant.fault_code != 0 && !is_commanding(msr, &grant) {
                self.phase = Phase::Acknowledging;
                return Some(Event::AcknowledgingFault(grant.fault_code));
            }
        }
        if stop
            && matches!(
                self.phase,
                Phase::Acknowledging | Phase::Requesting | Phase::Commanding
            )
        {
            self.enter(Phase::Stopping, now_s);
            return Some(Event::Stopping);
        }
        self.best_quality = self.best_quality.max(msr.intf.quality);
        let command_timeout = self.timeouts.command.as_secs_f64();
        match self.phase {
            Phase::Acknowledging => {
                if grant.fault_code == 0 {
                    self.enter(Phase::Requesting, now_s);
                    Some(Event::Requesting)
                } else if self.waited(now_s) > command_timeout {
                    let waited_s = self.waited(now_s);
                    self.fail(
                        LinkFault::FaultNotCleared {
                            code: grant.fault_code,
                            waited_s,
                        },
                        now_s,
                    )
                } else {
                    None
                }
            }
            Phase::Requesting => {
                if is_commanding(msr, &grant) {
                    if grant.strategy != self.strategy {
                        return self.fail(
                            LinkFault::WrongStrategy {
                                requested: self.strategy,
                                granted: grant.strategy,
                            },
                            now_s,
                        );
                    }
                    let waited_s = self.waited(now_s);
                    self.enter(Phase::Commanding, now_s);
                    Some(Event::Commanding(waited_s))
                } else if grant.fault_code != 0 {
                    self.fail(
                        LinkFault::StartRefused {
                            code: grant.fault_code,
                        },
                        now_s,
                    )
                } else if self.waited(now_s) > command_timeout {
                    let fault = LinkFault::NeverCommanded {
                        waited_s: self.waited(now_s),
                        best_quality: self.best_quality,
                        quality: msr.intf.quality,
                        answer_rate: msr.intf.stat.answer_rate,
                    };
                    self.fail(fault, now_s)
                } else {
                    None
                }
            }
            Phase::Commanding => {
                if is_commanding(msr, &grant) {
                    return None;
                }
                let code = match grant.fault_code {
                    0 => fault::LEFT_COMMAND_MODE,
                    code => code,
                };
                let fault = LinkFault::LeftCommandMode {
                    code,
                    quality: msr.intf.quality,
                    answer_rate: msr.intf.stat.answer_rate,
                    misses: msr.intf.stat.miss_counter,
                };
                self.fail(fault, now_s)
            }
            Phase::Stopping => {
                if msr.intf.state == InterfaceState::Monitor && !grant.started {
                    self.enter(Phase::Stopped, now_s);
                    Some(Event::Stopped)
                } else if self.waited(now_s) > self.timeouts.stop.as_secs_f64() {
                    self.enter(Phase::Stopped, now_s);
                    Some(Event::StopTimedOut)
                } else {
                    None
                }
            }
            Phase::Stopped | Phase::Failed(_) => None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TIMEOUTS: HandshakeTimeouts = HandshakeTimeouts {
        command: Duration::from_secs(1),
        stop: Duration::from_millis(100),
    };

    fn msr(state: InterfaceState, quality: Quality, grant: Grant) -> Msr {
        let mut m = Msr::default();
        m.intf.state = state;
        m.intf.quality = quality;
        m.intf.stat.answer_rate = 0.93;
        grant.write(&mut m.krl);
        m
    }

    fn monitor(quality: Quality) -> Msr {
        msr(InterfaceState::Monitor, quality, Grant::default())
    }

    fn granted(strategy: i32) -> Msr {
        msr(
            InterfaceState::Command,
            Quality::Perfect,
            Grant {
                strategy,
                started: true,
                fault_code: 0,
            },
        )
    }

    fn handshake() -> Handshake {
        Handshake::new(Strategy::CartesianImpedance, TIMEOUTS)
    }

    #[test]
    fn start_is_requested_until_granted_then_commanding() {
        let mut s = handshake();
        assert_eq!(s.step(&monitor(Quality::Bad), 0.0, false), None);
        assert_eq!(
            s.request(),
            Request {
                strategy: 20,
                start: true
            }
        );
        assert!(!s.commanding());
        assert_eq!(
            s.step(&granted(20), 0.25, false),
            Some(Event::Commanding(0.25))
        );
        assert!(s.commanding() && !s.holding());
        assert_eq!(
            s.request(),
            Request {
                strategy: 20,
                start: true
            }
        );
        assert_eq!(s.step(&granted(20), 0.3, false), None);
    }

    #[test]
    fn the_grant_wait_times_out_with_the_quality_in_the_message() {
        let mut s = handshake();
        s.step(&monitor(Quality::Bad), 0.0, false);
        s.step(&monitor(Quality::Bad), 0.5, false);
        let Some(Event::Failed(fault)) = s.step(&monitor(Quality::Bad), 1.01, false) else {
            panic!("no timeout: {:?}", s.phase());
        };
        assert_eq!(
            fault.to_string(),
            "KRC never reached command mode within 1.0 s: quality stayed BAD, answer rate 0.93"
        );
        assert!(s.finished());
        assert!(!s.request().start);
    }

    #[test]
    fn a_good_link_without_a_grant_points_at_the_krl_program() {
        let mut s = handshake();
        s.step(&monitor(Quality::Perfect), 0.0, false);
        let Some(Event::Failed(fault)) = s.step(&monitor(Quality::Ok), 2.0, false) else {
            panic!("no timeout");
        };
        let text = fault.to_string();
        assert!(
            text.contains("reached PERFECT at best, OK at the end"),
            "{text}"
        );
        assert!(text.contains("pushstack_fri"), "{text}");
    }

    #[test]
    fn a_fallback_while_commanding_fails_with_its_reason() {
        let mut s = handshake();
        s.step(&granted(20), 0.0, false);
        let mut fell = msr(
            InterfaceState::Monitor,
            Quality::Unacceptable,
            Grant {
                strategy: 0,
                started: false,
                fault_code: 1,
            },
        );
        fell.intf.stat.miss_counter = 48;
        let Some(Event::Failed(fault)) = s.step(&fell, 1.0, false) else {
            panic!("fallback not seen");
        };
        assert_eq!(fault.fallback_code(), 1);
        assert_eq!(
            fault.to_string(),
            "KRC left command mode: communication quality fell below BAD (fault 1); \
             quality UNACCEPTABLE, answer rate 0.93, 48 missed answers in total"
        );
        // Leaving without a code still counts, with the KRL program's code.
        let mut s = handshake();
        s.step(&granted(20), 0.0, false);
        let Some(Event::Failed(fault)) = s.step(&monitor(Quality::Ok), 1.0, false) else {
            panic!("fallback not seen");
        };
        assert_eq!(fault.fallback_code(), u32::from(fault::LEFT_COMMAND_MODE));
    }

    #[test]
    fn a_refused_start_and_a_wrong_strategy_fail() {
        let mut s = handshake();
        let refused = msr(
            InterfaceState::Monitor,
            Quality::Ok,
            Grant {
                strategy: 0,
                started: false,
                fault_code: 7,
            },
        );
        s.step(&monitor(Quality::Ok), 0.0, false);
        let Some(Event::Failed(fault)) = s.step(&refused, 0.1, false) else {
            panic!("refusal not seen");
        };
        assert!(
            fault.to_string().contains("cartPos did not mirror"),
            "{fault}"
        );
        let mut s = handshake();
        assert!(matches!(
            s.step(&granted(10), 0.0, false),
            Some(Event::Failed(LinkFault::WrongStrategy {
                requested: 20,
                granted: 10
            }))
        ));
    }

    #[test]
    fn a_pending_fault_is_acknowledged_before_the_start() {
        let mut s = handshake();
        let pending = msr(
            InterfaceState::Monitor,
            Quality::Ok,
            Grant {
                strategy: 0,
                started: false,
                fault_code: 1,
            },
        );
        assert_eq!(
            s.step(&pending, 0.0, false),
            Some(Event::AcknowledgingFault(1))
        );
        assert!(!s.request().start);
        assert_eq!(s.step(&pending, 0.5, false), None);
        assert_eq!(
            s.step(&monitor(Quality::Ok), 0.6, false),
            Some(Event::Requesting)
        );
        assert!(s.request().start);
        // A fault that never clears times out.
        let mut s = handshake();
        s.step(&pending, 0.0, false);
        assert!(matches!(
            s.step(&pending, 1.5, false),
            Some(Event::Failed(LinkFault::FaultNotCleared { code: 1, .. }))
        ));
    }

    #[test]
    fn a_stop_lowers_the_request_once_at_rest_and_waits_for_monitor_mode() {
        let mut s = handshake();
        s.step(&granted(20), 0.0, false);
        assert_eq!(s.step(&granted(20), 0.1, true), Some(Event::Stopping));
        assert!(s.commanding() && s.holding());
        // Still moving: keep commanding while the motion ramps down.
        s.motion_at_rest(false);
        assert!(s.request().start);
        s.motion_at_rest(true);
        assert!(!s.request().start);
        assert_eq!(s.step(&granted(20), 0.15, true), None);
        assert_eq!(
            s.step(&monitor(Quality::Ok), 0.16, true),
            Some(Event::Stopped)
        );
        assert!(s.finished() && !s.commanding());
        // A KRC that stays in command mode is left after the stop timeout.
        let mut s = handshake();
        s.step(&granted(20), 0.0, false);
        s.step(&granted(20), 0.1, true);
        assert_eq!(s.step(&granted(20), 0.25, true), Some(Event::StopTimedOut));
        assert!(s.finished());
    }
}
