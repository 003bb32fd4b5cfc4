//! Configuration of the KRC emulator, validated before an emulator is built.
//!
//! The quality thresholds of the real KRC are not public. Every threshold here is a
//! parameter with a plausible default, so tests and users can model a strict or a forgiving
//! controller.

use thiserror::Error;

use fri_driver::lwr::{JOINT_LIMITS_RAD, N_JOINTS};
use fri_driver::protocol::Strategy;

use super::faults::FaultConfig;

/// Shortest cycle `friOpen` accepts, ms.
pub const MIN_CYCLE_MS: u32 = 1;
/// Longest cycle `friOpen` accepts, ms.
pub const MAX_CYCLE_MS: u32 = 100;

/// What the link must achieve, over the statistics window, to earn one quality level.
///
/// Latency and jitter are fractions of the cycle time: an answer is only useful before the
/// next cycle starts, so absolute limits would mean different things at 1 ms and at 100 ms.
/// The miss rate is one minus the answer rate, so it needs no threshold of its own.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QualityLevel {
    /// Lowest acceptable fraction of answered packets.
    pub min_answer_rate: f64,
    /// Highest acceptable mean latency, in cycles.
    pub max_latency_cycles: f64,
    /// Highest acceptable mean jitter, in cycles.
    pub max_jitter_cycles: f64,
    /// Most unanswered packets in a row. This is what makes quality react within a few
    /// cycles when the remote stops answering; the 100-packet averages alone would take
    /// dozens of cycles.
    pub max_consecutive_misses: u32,
}

/// Thresholds for the quality levels above UNACCEPTABLE. A link meeting none of them is
/// UNACCEPTABLE. Each level must be at least as strict as the one below it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QualityThresholds {
    /// PERFECT.
    pub perfect: QualityLevel,
    /// OK.
    pub ok: QualityLevel,
    /// BAD: the lowest level at which commanding continues.
    pub bad: QualityLevel,
}

impl Default for QualityThresholds {
    fn default() -> Self {
        QualityThresholds {
            perfect: QualityLevel {
                min_answer_rate: 0.99,
                max_latency_cycles: 0.3,
                max_jitter_cycles: 0.1,
                max_consecutive_misses: 0,
            },
            // One dropout is bridged by extrapolation and keeps the link OK.
            ok: QualityLevel {
                min_answer_rate: 0.95,
                max_latency_cycles: 0.6,
                max_jitter_cycles: 0.25,
                max_consecutive_misses: 1,
            },
            bad: QualityLevel {
                min_answer_rate: 0.8,
                max_latency_cycles: 0.9,
                max_jitter_cycles: 0.5,
                max_consecutive_misses: 3,
            },
        }
    }
}

/// Impedance used when the remote does not command it (no `*STIFF` / `*DAMP` flag).
///
/// The emulated robot is stiff, so these do not change its motion; they are reported by
/// [`KrcEmulator::active_impedance`](super::KrcEmulator::active_impedance).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Impedance {
    /// Cartesian stiffness, natural order x y z (N/m) then Rx Ry Rz (N·m/rad).
    pub cart_stiffness: [f64; 6],
    /// Cartesian damping, normalised, natural order.
    pub cart_damping: [f64; 6],
    /// Joint stiffness, N·m/rad.
    pub jnt_stiffness: [f64; N_JOINTS],
    /// Joint damping, normalised.
    pub jnt_damping: [f64; N_JOINTS],
}

impl Default for Impedance {
    fn default() -> Self {
        Impedance {
            cart_stiffness: [2000.0, 2000.0, 2000.0, 200.0, 200.0, 200.0],
            cart_damping: [0.7; 6],
            jnt_stiffness: [1000.0; N_JOINTS],
            jnt_damping: [0.7; N_JOINTS],
        }
    }
}

/// Which reported frame a remote must mirror in `cartPos` before Cartesian commanding.
///
/// Public drivers disagree on this, so the emulator lets it be chosen. While the robot is at
/// rest, as it is in monitor mode, the two frames coincide.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum CartMirrorReference {
    /// `msrCartPos`.
    Measured,
    /// `cmdCartPos`.
    Commanded,
    /// Either of the two.
    #[default]
    Either,
}

/// Frame in which `estExtTcpFT` is reported.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum TcpWrenchFrame {
    /// The robot base frame.
    Base,
    /// The flange frame (the emulated robot has no tool, so TCP = flange).
    #[default]
    Flange,
}

/// Everything that parameterises a [`KrcEmulator`](super::KrcEmulator).
#[derive(Clone, Debug, PartialEq)]
pub struct KrcConfig {
    /// FRI cycle, as passed to `friOpen`, ms (1..=100).
    pub cycle_time_ms: u32,
    /// Quality levels.
    pub quality: QualityThresholds,
    /// Consecutive cycles at quality OK or better before the KRL program grants a start
    /// request.
    pub good_cycles_to_command: u32,
    /// Joint positions at power-on, rad.
    pub initial_joints: [f64; N_JOINTS],
    /// Strategy selected before any remote request; reported in `robot.control`.
    pub strategy: Strategy,
    /// Impedance when not commanded.
    pub impedance: Impedance,
    /// How far a mirrored `jntPos` may be from the KRC setpoint, rad. The wire carries f32,
    /// so this cannot be much below 1e-6.
    pub joint_mirror_tolerance_rad: f64,
    /// How far a mirrored `cartPos` may be from the reference frame, m.
    pub cart_mirror_tolerance_m: f64,
    /// How far a mirrored `cartPos` may be rotated from the reference frame, rad.
    pub cart_mirror_tolerance_rad: f64,
    /// Which frame `cartPos` must mirror.
    pub cart_mirror_reference: CartMirrorReference,
    /// Fraction of the published joint speed caps that the KRC enforces (0, 1].
    pub speed_cap_scale: f64,
    /// Damping of the least-squares inverse kinematics in Cartesian mode.
    pub dls_damping: f64,
    /// Frame of the reported external wrench.
    pub tcp_wrench_frame: TcpWrenchFrame,
    /// Injected faults.
    pub faults: FaultConfig,
}

impl Default for KrcConfig {
    fn default() -> Self {
        KrcConfig {
            cycle_time_ms: 1,
            quality: QualityThresholds::default(),
            good_cycles_to_command: 20,
            // Elbow and wrist bent: away from the stretched-out singularity at zero.
            initial_joints: [0.0, 0.5, 0.0, -1.5, 0.0, 1.0, 0.0],
            strategy: Strategy::JointPosition,
            impedance: Impedance::default(),
            joint_mirror_tolerance_rad: 1e-4,
            cart_mirror_tolerance_m: 1e-4,
            cart_mirror_tolerance_rad: 1e-3,
            cart_mirror_reference: CartMirrorReference::Either,
            speed_cap_scale: 1.0,
            dls_damping: 0.02,
            tcp_wrench_frame: TcpWrenchFrame::Flange,
            faults: FaultConfig::default(),
        }
    }
}

/// Why a [`KrcConfig`] was refused.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum ConfigError {
    /// The cycle time is outside what `friOpen` accepts.
    #[error("cycle time {0} ms is outside {MIN_CYCLE_MS}..={MAX_CYCLE_MS} ms")]
    CycleTime(u32),
    /// A numeric parameter is out of its range (or not finite).
    #[error("{field} = {value} is out of range: must be {allowed}")]
    OutOfRange {
        /// Parameter name.
        field: &'static str,
        /// Value given.
        value: f64,
        /// The allowed range, in words.
        allowed: &'static str,
    },
    /// A quality level is more lenient than the level below it.
    #[error("quality threshold {field} of {better} is more lenient than that of {worse}")]
    QualityNotOrdered {
        /// Parameter name.
        field: &'static str,
        /// The higher level.
        better: &'static str,
        /// The lower level.
        worse: &'static str,
    },
    /// An initial joint position is outside the joint limits.
    #[error("initial position of joint {joint} is {value} rad, outside ±{limit} rad")]
    InitialJointOutsideLimits {
        /// Joint number, 1-based.
        joint: usize,
        /// Value given.
        value: f64,
        /// Limit of that joint.
        limit: f64,
    },
}

fn check(
    field: &'static str,
    value: f64,
    ok: bool,
    allowed: &'static str,
) -> Result<(), ConfigError> {
    if ok && value.is_finite() {
        Ok(())
    } else {
        Err(ConfigError::OutOfRange {
            field,
            value,
            allowed,
        })
    }
}

/// Checks a value that must be finite and > 0.
pub(crate) fn check_positive(field: &'static str, value: f64) -> Result<(), ConfigError> {
    check(field, value, value > 0.0, "finite and > 0")
}

/// Checks a value that must be finite and >= 0.
pub(crate) fn check_non_negative(field: &'static str, value: f64) -> Result<(), ConfigError> {
    check(field, value, value >= 0.0, "finite and >= 0")
}

/// Checks a value that must be in [0, 1].
pub(crate) fn check_fraction(field: &'static str, value: f64) -> Result<(), ConfigError> {
    check(field, value, (0.0..=1.0).contains(&value), "in [0, 1]")
}

impl QualityLevel {
    fn validate(&self) -> Result<(), ConfigError> {
        check_fraction("min_answer_rate", self.min_answer_rate)?;
        check_non_negative("max_latency_cycles", self.max_latency_cycles)?;
        check_non_negative("max_jitter_cycles", self.max_jitter_cycles)
    }

    /// Whether `self` asks at least as much as `worse` in every criterion.
    fn ordered_against(
        &self,
        worse: &QualityLevel,
        better_name: &'static str,
        worse_name: &'static str,
    ) -> Result<(), ConfigError> {
        let not_ordered = |field| ConfigError::QualityNotOrdered {
            field,
            better: better_name,
            worse: worse_name,
        };
        if self.min_answer_rate < worse.min_answer_rate {
            return Err(not_ordered("min_answer_rate"));
        }
        if self.max_latency_cycles > worse.max_latency_cycles {
            return Err(not_ordered("max_latency_cycles"));
        }
        if self.max_jitter_cycles > worse.max_jitter_cycles {
            return Err(not_ordered("max_jitter_cycles"));
        }
        if self.max_consecutive_misses > worse.max_consecutive_misses {
            return Err(not_ordered("max_consecutive_misses"));
        }
        Ok(())
    }
}

impl QualityThresholds {
    fn validate(&self) -> Result<(), ConfigError> {
        self.perfect.validate()?;
        self.ok.validate()?;
        self.bad.validate()?;
        self.perfect.ordered_against(&self.ok, "PERFECT", "OK")?;
        self.ok.ordered_against(&self.bad, "OK", "BAD")
    }
}

impl Impedance {
    fn validate(&self) -> Result<(), ConfigError> {
        for &k in self.cart_stiffness.iter().chain(&self.jnt_stiffness) {
            check_non_negative("impedance stiffness", k)?;
        }
        for &d in self.cart_damping.iter().chain(&self.jnt_damping) {
            check_fraction("impedance damping", d)?;
        }
        Ok(())
    }
}

impl KrcConfig {
    /// The cycle time in seconds.
    pub fn cycle_time_s(&self) -> f64 {
        f64::from(self.cycle_time_ms) * 1e-3
    }

    /// Checks every parameter; [`KrcEmulator::new`](super::KrcEmulator::new) calls this.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if !(MIN_CYCLE_MS..=MAX_CYCLE_MS).contains(&self.cycle_time_ms) {
            return Err(ConfigError::CycleTime(self.cycle_time_ms));
        }
        self.quality.validate()?;
        if self.good_cycles_to_command == 0 {
            return Err(ConfigError::OutOfRange {
                field: "good_cycles_to_command",
                value: 0.0,
                allowed: ">= 1",
            });
        }
        for (i, (&q, &limit)) in self
            .initial_joints
            .iter()
            .zip(&JOINT_LIMITS_RAD)
            .enumerate()
        {
            if !(q.is_finite() && q.abs() <= limit) {
                return Err(ConfigError::InitialJointOutsideLimits {
                    joint: i + 1,
                    value: q,
                    limit,
                });
            }
        }
        self.impedance.validate()?;
        check_positive(
            "joint_mirror_tolerance_rad",
            self.joint_mirror_tolerance_rad,
        )?;
        check_positive("cart_mirror_tolerance_m", self.cart_mirror_tolerance_m)?;
        check_positive("cart_mirror_tolerance_rad", self.cart_mirror_tolerance_rad)?;
        check(
            "speed_cap_scale",
            self.speed_cap_scale,
            self.speed_cap_scale > 0.0 && self.speed_cap_scale <= 1.0,
            "in (0, 1]",
        )?;
        check_positive("dls_damping", self.dls_damping)?;
        self.faults.validate()
    }
}
