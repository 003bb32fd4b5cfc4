//! The plant's command gate: every plant (simulated or real) passes the newest twist command
//! through it once per cycle. Whatever the controller does, what leaves the gate is a finite
//! twist within the limits, or a hold.

use shared_types::{command_flags, status, Frame, Twist, TwistCommand};

/// Limits the gate enforces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GateLimits {
    /// A command answering state `k` is valid in cycles `k ..= k + stale_cycles - 1`.
    pub stale_cycles: u64,
    /// Per-axis |v| limit, m/s.
    pub max_linear: f64,
    /// Per-axis |omega| limit, rad/s.
    pub max_angular: f64,
}

/// What the plant applies this cycle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Admitted {
    /// The twist to apply (zero when holding).
    pub twist: Twist,
    /// The frame of `twist`.
    pub frame: Frame,
    /// [`status`] bits describing the decision.
    pub status: u32,
    /// `seq` of the command applied, if one was.
    pub command_seq: Option<u64>,
}

/// Why the newest command was rejected (for the one-time log line).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rejection {
    /// A twist component was NaN or infinite.
    NonFinite(&'static str),
    /// The frame code is unknown.
    UnknownFrame(u32),
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Rejection::NonFinite(field) => write!(f, "non-finite value in `{field}`"),
            Rejection::UnknownFrame(code) => write!(f, "unknown frame code {code}"),
        }
    }
}

/// Counts what it held, clamped and rejected.
#[derive(Debug, Clone)]
pub struct CommandGate {
    limits: GateLimits,
    /// Cycles held for want of a fresh command.
    pub missed: u64,
    /// Commands clamped to the limits.
    pub clamped: u64,
    /// Commands rejected.
    pub rejected: u64,
    /// The first rejection, kept so the plant can report it once.
    pub first_rejection: Option<Rejection>,
}

fn hold(status: u32) -> Admitted {
    Admitted {
        twist: Twist::default(),
        frame: Frame::World,
        status: status | status::HOLDING,
        command_seq: None,
    }
}

fn check_finite(twist: &Twist) -> Result<(), Rejection> {
    const LINEAR: [&str; 3] = ["twist.linear.x", "twist.linear.y", "twist.linear.z"];
    const ANGULAR: [&str; 3] = ["twist.angular.x", "twist.angular.y", "twist.angular.z"];
    for i in 0..3 {
        if !twist.linear[i].is_finite() {
            return Err(Rejection::NonFinite(LINEAR[i]));
        }
        if !twist.angular[i].is_finite() {
            return Err(Rejection::NonFinite(ANGULAR[i]));
        }
    }
    Ok(())
}

/// Clamp each component to ±limit; returns whether anything changed. Shared with the
/// controller, which clamps before sending, so that both ends agree on what "over the limit"
/// means.
pub fn clamp_components(values: &mut [f64; 3], limit: f64) -> bool {
    let mut changed = false;
    for v in values.iter_mut() {
        let c = v.clamp(-limit, limit);
        changed |= c != *v;
        *v = c;
    }
    changed
}

impl CommandGate {
    /// A gate with nothing counted yet.
    pub fn new(limits: GateLimits) -> Self {
        Self {
            limits,
            missed: 0,
            clamped: 0,
            rejected: 0,
            first_rejection: None,
        }
    }

    /// Decide what to apply in plant cycle `cycle` given the newest command received.
    pub fn admit(&mut self, newest: Option<&TwistCommand>, cycle: u64) -> Admitted {
        let Some(command) = newest else {
            self.missed += 1;
            return hold(status::COMMAND_STALE);
        };
        // Commands answering a future state cannot exist; treat them as stale too.
        let age = cycle.checked_sub(command.answers_state);
        if !matches!(age, Some(a) if a < self.limits.stale_cycles) {
            self.missed += 1;
            return hold(status::COMMAND_STALE);
        }
        let frame = match Frame::try_from(command.frame) {
            Ok(frame) => frame,
            Err(_) => return self.reject(Rejection::UnknownFrame(command.frame)),
        };
        if let Err(rejection) = check_finite(&command.twist) {
            return self.reject(rejection);
        }
        if command.flags & command_flags::HOLD != 0 {
            return Admitted {
                command_seq: Some(command.seq),
                ..hold(0)
            };
        }
        let mut twist = command.twist;
        let clamped = clamp_components(&mut twist.linear, self.limits.max_linear)
            | clamp_components(&mut twist.angular, self.limits.max_angular);
        let mut bits = 0;
        if clamped {
            self.clamped += 1;
            bits |= status::COMMAND_CLAMPED;
        }
        Admitted {
            twist,
            frame,
            status: bits,
            command_seq: Some(command.seq),
        }
    }

    fn reject(&mut self, rejection: Rejection) -> Admitted {
        self.rejected += 1;
        self.first_rejection.get_or_insert(rejection);
        hold(status::COMMAND_REJECTED)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gate() -> CommandGate {
        CommandGate::new(GateLimits {
            stale_cycles: 3,
            max_linear: 0.1,
            max_angular: 0.5,
        })
    }

    fn command(answers: u64, vy: f64) -> TwistCommand {
        TwistCommand {
            seq: answers + 1,
            answers_state: answers,
            twist: Twist {
                linear: [0.0, vy, 0.0],
                angular: [0.0; 3],
            },
            frame: Frame::Tool as u32,
            ..Default::default()
        }
    }

    #[test]
    fn fresh_command_passes_unchanged() {
        let mut g = gate();
        let a = g.admit(Some(&command(10, 0.05)), 10);
        assert_eq!(a.twist.linear, [0.0, 0.05, 0.0]);
        assert_eq!(a.frame, Frame::Tool);
        assert_eq!(a.status, 0);
        assert_eq!(a.command_seq, Some(11));
    }

    #[test]
    fn command_is_valid_for_stale_cycles_then_holds() {
        let mut g = gate();
        let c = command(10, 0.05);
        for cycle in 10..13 {
            assert_eq!(g.admit(Some(&c), cycle).status, 0, "cycle {cycle}");
        }
        let a = g.admit(Some(&c), 13);
        assert_eq!(a.twist, Twist::default());
        assert_eq!(a.status, status::HOLDING | status::COMMAND_STALE);
        assert_eq!(g.missed, 1);
        g.admit(None, 14);
        assert_eq!(g.missed, 2);
    }

    #[test]
    fn a_command_from_the_future_is_stale() {
        let mut g = gate();
        assert_ne!(
            g.admit(Some(&command(20, 0.01)), 10).status & status::HOLDING,
            0
        );
    }

    #[test]
    fn over_limit_is_clamped_and_counted() {
        let mut g = gate();
        let mut c = command(5, 3.0);
        c.twist.angular[2] = -9.0;
        let a = g.admit(Some(&c), 5);
        assert_eq!(a.twist.linear[1], 0.1);
        assert_eq!(a.twist.angular[2], -0.5);
        assert_eq!(a.status, status::COMMAND_CLAMPED);
        assert_eq!(g.clamped, 1);
    }

    #[test]
    fn non_finite_values_are_rejected_with_the_field_named() {
        let mut g = gate();
        let mut c = command(5, 0.0);
        c.twist.angular[1] = f64::NAN;
        let a = g.admit(Some(&c), 5);
        assert_eq!(a.twist, Twist::default());
        assert_eq!(a.status, status::HOLDING | status::COMMAND_REJECTED);
        assert_eq!(g.rejected, 1);
        assert_eq!(
            g.first_rejection.unwrap().to_string(),
            "non-finite value in `twist.angular.y`"
        );
        c.twist.angular[1] = 0.0;
        c.twist.linear[0] = f64::INFINITY;
        g.admit(Some(&c), 5);
        assert_eq!(g.rejected, 2);
    }

    #[test]
    fn clamp_components_reports_clamping() {
        let mut v = [0.5, -0.01, -2.0];
        assert!(clamp_components(&mut v, 0.1));
        assert_eq!(v, [0.1, -0.01, -0.1]);
        assert!(!clamp_components(&mut v, 0.1));
    }

    #[test]
    fn unknown_frame_is_rejected() {
        let mut g = gate();
        let mut c = command(5, 0.0);
        c.frame = 42;
        assert_ne!(g.admit(Some(&c), 5).status & status::COMMAND_REJECTED, 0);
        assert_eq!(g.first_rejection, Some(Rejection::UnknownFrame(42)));
    }

    #[test]
    fn hold_flag_holds_without_counting_a_miss() {
        let mut g = gate();
        let mut c = command(5, 0.05);
        c.flags = command_flags::HOLD;
        let a = g.admit(Some(&c), 5);
        assert_eq!(a.twist, Twist::default());
        assert_eq!(a.status, status::HOLDING);
        assert_eq!(g.missed, 0);
    }
}
