//! Why the KRC left (or refused to enter) command mode.

use std::fmt;

use fri_driver::codec::{CmdFlags, Quality};
use fri_driver::lwr::KinematicsError;
use fri_driver::protocol::{fault, quality_name, Strategy};

/// A fault that stops the drives and puts the interface back in monitor mode.
///
/// Joints are numbered from 1 in chain order. Angles are stored in rad and displayed in
/// degrees, as on the teach pendant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum FallbackReason {
    /// Communication quality fell below BAD while commanding.
    QualityTooLow {
        /// Quality reached.
        quality: Quality,
    },
    /// The commanded setpoint lies outside a joint's position limit.
    JointLimit {
        /// Joint number, 1-based.
        joint: usize,
        /// Commanded position, rad.
        commanded_rad: f64,
        /// The joint's limit (±), rad.
        limit_rad: f64,
    },
    /// The commanded setpoint moves a joint faster than its speed cap.
    JointSpeed {
        /// Joint number, 1-based.
        joint: usize,
        /// Speed implied by the step from the previous setpoint, rad/s.
        speed_rad_s: f64,
        /// Enforced cap, rad/s.
        cap_rad_s: f64,
    },
    /// `cmdFlags` differ from those the remote entered command mode with.
    CmdFlagsChanged {
        /// Flags at entry.
        from: CmdFlags,
        /// Flags received.
        to: CmdFlags,
    },
    /// The remote requested another strategy while commanding.
    StrategyChanged {
        /// Strategy number in use.
        from: i32,
        /// Strategy number requested.
        to: i32,
    },
    /// On entry, `jntPos` did not mirror `cmdJntPos + cmdJntPosFriOffset`.
    UnmirroredJointSetpoint {
        /// Joint number, 1-based.
        joint: usize,
        /// `jntPos` received, rad.
        commanded_rad: f64,
        /// The setpoint it should have mirrored, rad.
        setpoint_rad: f64,
    },
    /// On entry (Cartesian impedance), `cartPos` did not mirror the reported frame.
    UnmirroredCartesianFrame {
        /// Distance between the frames' origins, m.
        position_error_m: f64,
        /// Angle between the frames' orientations, rad.
        rotation_error_rad: f64,
    },
    /// A start request named a strategy the emulated KRL program does not offer.
    UnsupportedStrategy {
        /// Strategy number requested.
        requested: i32,
    },
    /// On entry, `cmdFlags` do not fit the requested strategy.
    UnsuitableCmdFlags {
        /// Strategy requested.
        strategy: Strategy,
        /// Flags received.
        flags: CmdFlags,
    },
    /// The Cartesian setpoint could not be converted into joint positions.
    InverseKinematics(KinematicsError),
}

impl FallbackReason {
    /// Numeric code reported in `robot.error` and in the handshake's fault field
    /// ([`fault`]).
    pub const fn code(&self) -> u16 {
        match self {
            FallbackReason::QualityTooLow { .. } => fault::QUALITY_TOO_LOW,
            FallbackReason::JointLimit { .. } => fault::JOINT_LIMIT,
            FallbackReason::JointSpeed { .. } => fault::JOINT_SPEED,
            FallbackReason::CmdFlagsChanged { .. } => fault::CMD_FLAGS_CHANGED,
            FallbackReason::StrategyChanged { .. } => fault::STRATEGY_CHANGED,
            FallbackReason::UnmirroredJointSetpoint { .. } => fault::UNMIRRORED_JOINT_SETPOINT,
            FallbackReason::UnmirroredCartesianFrame { .. } => fault::UNMIRRORED_CARTESIAN_FRAME,
            FallbackReason::UnsupportedStrategy { .. } => fault::UNSUPPORTED_STRATEGY,
            FallbackReason::UnsuitableCmdFlags { .. } => fault::UNSUITABLE_CMD_FLAGS,
            FallbackReason::InverseKinematics(_) => fault::INVERSE_KINEMATICS,
        }
    }
}

impl fmt::Display for FallbackReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            FallbackReason::QualityTooLow { quality } => write!(
                f,
                "FRI communication quality {} is below BAD: command mode aborted, drives stopped",
                quality_name(quality)
            ),
            FallbackReason::JointLimit {
                joint,
                commanded_rad,
                limit_rad,
            } => write!(
                f,
                "FRI setpoint violates the position limit of joint {joint}: {:.2}° commanded, \
                 limit ±{:.1}°; drives stopped",
                commanded_rad.to_degrees(),
                limit_rad.to_degrees()
            ),
            FallbackReason::JointSpeed {
                joint,
                speed_rad_s,
                cap_rad_s,
            } => write!(
                f,
                "FRI setpoint violates the speed cap of joint {joint}: {:.1}°/s commanded, \
                 cap {:.1}°/s; drives stopped",
                speed_rad_s.to_degrees(),
                cap_rad_s.to_degrees()
            ),
            FallbackReason::CmdFlagsChanged { from, to } => write!(
                f,
                "FRI cmdFlags changed in command mode from {:#06x} to {:#06x}: \
                 flags may only change in monitor mode; drives stopped",
                from.0, to.0
            ),
            FallbackReason::StrategyChanged { from, to } => write!(
                f,
                "control strategy change from {from} to {to} requested in command mode: \
                 the strategy may only change in monitor mode; drives stopped"
            ),
            FallbackReason::UnmirroredJointSetpoint {
                joint,
                commanded_rad,
                setpoint_rad,
            } => write!(
                f,
                "interpolation error on entering command mode: jntPos of joint {joint} is \
                 {commanded_rad:.6} rad but the setpoint cmdJntPos + cmdJntPosFriOffset is \
                 {setpoint_rad:.6} rad"
            ),
            FallbackReason::UnmirroredCartesianFrame {
                position_error_m,
                rotation_error_rad,
            } => write!(
                f,
                "interpolation error on entering command mode: cartPos is {:.2} mm and \
                 {:.3}° away from the current Cartesian frame",
                position_error_m * 1e3,
                rotation_error_rad.to_degrees()
            ),
            FallbackReason::UnsupportedStrategy { requested } => write!(
                f,
                "start refused: control strategy {requested} is not available \
                 (10 joint position, 20 Cartesian impedance)"
            ),
            FallbackReason::UnsuitableCmdFlags { strategy, flags } => write!(
                f,
                "start refused: cmdFlags {:#06x} do not fit the {} strategy",
                flags.0,
                strategy.name()
            ),
            FallbackReason::InverseKinematics(e) => write!(
                f,
                "Cartesian setpoint cannot be reached: {e}; drives stopped"
            ),
        }
    }
}

/// One fallback, with when it happened.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fallback {
    /// Why.
    pub reason: FallbackReason,
    /// Cycle of the measurement that first reported it.
    pub cycle: u64,
    /// Emulator time, s.
    pub time_s: f64,
}

impl fmt::Display for Fallback {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "cycle {} (t = {:.3} s): {}",
            self.cycle, self.time_s, self.reason
        )
    }
}
