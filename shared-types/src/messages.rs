//! The zero-copy messages exchanged over shared memory.
//!
//! Every type is `#[repr(C)]`, contains only plain numbers and fixed arrays (no pointers, no
//! enums whose invalid bit patterns would be undefined behaviour when read from shared memory)
//! and carries a versioned `#[type_name]`. iceoryx2 compares the type name, size and alignment
//! when a port opens a service, so a process built from another revision of these types fails
//! at start with an incompatible-type error instead of misreading bytes.
//!
//! Units are SI (m, s, rad, N, N·m). Frames are right-handed with z up in the world.
//! Enumerations travel as `u32` codes; the typed views (`Frame`, `ActionKind`, ...) convert
//! with `TryFrom` and reject unknown codes.
//!
//! Each struct is also the one description of its message (`#[derive(Described)]`, see
//! [`crate::describe`]): the `#[describe(...)]` attributes say what each field means, and every
//! other form of the message (JSON, JSON Schema, CSV, trace columns) is derived from them.

use iceoryx2::prelude::ZeroCopySend;

use crate::describe::{self, Code, Described, JOINTS7, QUATERNION, VECTOR3};

/// Bumped whenever any message layout changes; part of every type name.
pub const LAYOUT_VERSION: u32 = 6;

/// Position and orientation of a frame.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend, Described)]
#[type_name("pushstack.Pose.v6")]
pub struct Pose {
    /// Origin in the parent frame, m.
    #[describe(about = "Origin in the world frame", unit = "m", axes = VECTOR3)]
    pub position: [f64; 3],
    /// Orientation as a unit quaternion `[x, y, z, w]`.
    #[describe(about = "Orientation as a unit quaternion", axes = QUATERNION)]
    pub orientation: [f64; 4],
}

impl Default for Pose {
    fn default() -> Self {
        Self {
            position: [0.0; 3],
            orientation: [0.0, 0.0, 0.0, 1.0],
        }
    }
}

/// Linear and angular velocity.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Described)]
#[type_name("pushstack.Twist.v6")]
pub struct Twist {
    /// m/s.
    #[describe(about = "Linear velocity", unit = "m/s", axes = VECTOR3, short = "v")]
    pub linear: [f64; 3],
    /// rad/s.
    #[describe(about = "Angular velocity", unit = "rad/s", axes = VECTOR3, short = "w")]
    pub angular: [f64; 3],
}

/// Force then torque: the wrench the environment applies to the end-effector.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Described)]
#[type_name("pushstack.Wrench.v6")]
pub struct Wrench {
    /// N.
    #[describe(about = "Force", unit = "N", axes = VECTOR3, short = "f")]
    pub force: [f64; 3],
    /// N·m, about the frame's origin.
    #[describe(about = "Torque about the frame origin", unit = "N·m", axes = VECTOR3, short = "t")]
    pub torque: [f64; 3],
}

impl Wrench {
    /// The six components in the order Fx, Fy, Fz, Tx, Ty, Tz.
    pub fn components(&self) -> [f64; 6] {
        let [fx, fy, fz] = self.force;
        let [tx, ty, tz] = self.torque;
        [fx, fy, fz, tx, ty, tz]
    }

    /// A wrench from its components in the order of [`Wrench::components`].
    pub fn from_components(c: [f64; 6]) -> Self {
        Self {
            force: [c[0], c[1], c[2]],
            torque: [c[3], c[4], c[5]],
        }
    }
}

/// Frames a vector can be expressed in.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Frame {
    /// The fixed world frame: z up, origin on the table top.
    World = 0,
    /// The tool frame at the end-effector: x along the pushing face, y the push direction
    /// (the face's outward normal), z up. It yaws with the end-effector.
    Tool = 1,
}

impl Frame {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Frame::World => "world",
            Frame::Tool => "tool",
        }
    }

    /// A frame code's readable names, for the forms of a message.
    pub const CODE: Code = Code {
        name_about: "world, tool or unknown",
        name: |code| Frame::try_from(code).ok().map(Frame::name),
        in_tables: false,
    };
}

impl TryFrom<u32> for Frame {
    type Error = UnknownCode;
    fn try_from(code: u32) -> Result<Self, Self::Error> {
        match code {
            0 => Ok(Frame::World),
            1 => Ok(Frame::Tool),
            _ => Err(UnknownCode {
                what: "frame",
                code,
            }),
        }
    }
}

/// A `u32` code on the wire that names no known variant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} code {code}")]
pub struct UnknownCode {
    /// Which enumeration.
    pub what: &'static str,
    /// The code received.
    pub code: u32,
}

/// Status bits of [`RobotState::status`].
pub mod status {
    use crate::describe::{Flag, FlagGroup, Flags};

    /// The plant applied a hold (zero twist) this cycle instead of a command.
    pub const HOLDING: u32 = 1 << 0;
    /// The newest command was older than the allowed number of cycles (or missing).
    pub const COMMAND_STALE: u32 = 1 << 1;
    /// The newest command was rejected (non-finite value or unknown frame).
    pub const COMMAND_REJECTED: u32 = 1 << 2;
    /// The newest command exceeded the velocity limits and was clamped.
    pub const COMMAND_CLAMPED: u32 = 1 << 3;
    /// The plant is a simulation (ground truth is published).
    pub const SIMULATED: u32 = 1 << 4;
    /// The plant is shutting down; this is its last state.
    pub const SHUTTING_DOWN: u32 = 1 << 5;
    /// A protective limit on the measured wrench was exceeded: the plant holds still for the
    /// rest of its run (latched; [`RobotState::protective_stop`] says which limit).
    pub const PROTECTIVE_STOP: u32 = 1 << 6;
    /// The command would have carried the TCP out of the protective workspace box and was
    /// clamped to its boundary.
    pub const WORKSPACE_CLAMPED: u32 = 1 << 7;
    /// The robot controller did not get the previous cycle's command in time (FRI: its
    /// missed-answer counter rose), so the robot kept its last commanded position for a cycle
    /// and this measurement carries the jolt of stopping and catching up. The simulated plant
    /// never sets it: its own holds are [`HOLDING`].
    pub const ANSWER_MISSED: u32 = 1 << 8;

    /// Every bit by name, for the forms of a message.
    pub const FLAGS: Flags = Flags {
        group: Some(FlagGroup {
            name: "status_flags",
            title: "StatusFlags",
            about: "The status bits one by one",
        }),
        bits: &[
            Flag {
                name: "holding",
                bit: HOLDING,
                about: "Held still instead of a command",
            },
            Flag {
                name: "command_stale",
                bit: COMMAND_STALE,
                about: "Newest command too old or missing",
            },
            Flag {
                name: "command_rejected",
                bit: COMMAND_REJECTED,
                about: "Newest command rejected",
            },
            Flag {
                name: "command_clamped",
                bit: COMMAND_CLAMPED,
                about: "Newest command clamped to the limits",
            },
            Flag {
                name: "simulated",
                bit: SIMULATED,
                about: "The plant is a simulation",
            },
            Flag {
                name: "shutting_down",
                bit: SHUTTING_DOWN,
                about: "The plant's last state",
            },
            Flag {
                name: "protective_stop",
                bit: PROTECTIVE_STOP,
                about: "A protective wrench limit was exceeded; holding still",
            },
            Flag {
                name: "workspace_clamped",
                bit: WORKSPACE_CLAMPED,
                about: "Command clamped to the workspace box",
            },
            Flag {
                name: "answer_missed",
                bit: ANSWER_MISSED,
                about: "The robot missed the last command and kept its position for a cycle",
            },
        ],
    };
}

/// One component of a wrench, as a protective stop names it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum WrenchAxis {
    /// Force along x.
    Fx = 1,
    /// Force along y.
    Fy = 2,
    /// Force along z.
    Fz = 3,
    /// Torque about x.
    Tx = 4,
    /// Torque about y.
    Ty = 5,
    /// Torque about z.
    Tz = 6,
}

impl WrenchAxis {
    /// In the order of [`Wrench::components`].
    pub const ALL: [WrenchAxis; 6] = [
        WrenchAxis::Fx,
        WrenchAxis::Fy,
        WrenchAxis::Fz,
        WrenchAxis::Tx,
        WrenchAxis::Ty,
        WrenchAxis::Tz,
    ];

    /// As a person writes it: `F_z`, `tau_x`.
    pub fn name(self) -> &'static str {
        match self {
            WrenchAxis::Fx => "F_x",
            WrenchAxis::Fy => "F_y",
            WrenchAxis::Fz => "F_z",
            WrenchAxis::Tx => "tau_x",
            WrenchAxis::Ty => "tau_y",
            WrenchAxis::Tz => "tau_z",
        }
    }

    /// `N` or `N·m`.
    pub fn unit(self) -> &'static str {
        if (self as u32) <= 3 {
            "N"
        } else {
            "N·m"
        }
    }

    /// A wrench axis code's readable names (0 is none), for the forms of a message.
    pub const CODE: Code = Code {
        name_about: "F_x .. tau_z, none or unknown",
        name: |code| match code {
            0 => Some("none"),
            _ => WrenchAxis::try_from(code).ok().map(WrenchAxis::name),
        },
        in_tables: false,
    };
}

impl TryFrom<u32> for WrenchAxis {
    type Error = UnknownCode;
    fn try_from(code: u32) -> Result<Self, Self::Error> {
        WrenchAxis::ALL
            .into_iter()
            .find(|axis| *axis as u32 == code)
            .ok_or(UnknownCode {
                what: "wrench axis",
                code,
            })
    }
}

/// The protective limit that stopped the plant, if one did.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Described)]
#[type_name("pushstack.ProtectiveStop.v6")]
pub struct ProtectiveStop {
    /// The [`WrenchAxis`] whose limit was exceeded; 0 while none was.
    #[describe(about = "Wrench axis whose limit was exceeded, 0 if none", code = WrenchAxis::CODE)]
    pub axis: u32,
    /// The measured value that exceeded the limit (N or N·m).
    #[describe(about = "Measured value that exceeded the limit")]
    pub value: f64,
    /// The limit, a magnitude (N or N·m).
    #[describe(about = "The limit exceeded, a magnitude")]
    pub limit: f64,
}

impl ProtectiveStop {
    /// The axis, if a stop happened.
    pub fn axis(&self) -> Option<WrenchAxis> {
        WrenchAxis::try_from(self.axis).ok()
    }
}

impl std::fmt::Display for ProtectiveStop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.axis() {
            Some(axis) => {
                // One decimal, unless that would read as the limit itself.
                let value = self.value.abs();
                let decimals = if (value * 10.0).round() / 10.0 > self.limit {
                    1
                } else {
                    3
                };
                write!(
                    f,
                    "|{}| {value:.decimals$} {unit} > {} {unit}",
                    axis.name(),
                    self.limit,
                    unit = axis.unit()
                )
            }
            None => write!(f, "no protective stop"),
        }
    }
}

/// What the plant measured at the start of cycle `seq`. Published once per cycle.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Described)]
#[type_name("pushstack.RobotState.v6")]
#[describe(about = "What the plant measured in one cycle")]
pub struct RobotState {
    /// Cycle number, starting at 0, +1 per cycle.
    #[describe(about = "Cycle number, +1 per cycle")]
    pub seq: u64,
    /// Plant time of this measurement, ns since the plant started.
    #[describe(about = "Plant time, ns since the plant started")]
    pub stamp_ns: u64,
    /// Tool centre point (the robot flange plus tool offset) in the world frame.
    #[describe(about = "Tool centre point in the world frame")]
    pub tcp_pose: Pose,
    /// Velocity of the TCP in the world frame.
    #[describe(about = "Velocity of the TCP in the world frame")]
    pub tcp_twist: Twist,
    /// Measured wrench, expressed in `wrench_frame` (normally [`Frame::Tool`]).
    #[describe(about = "Wrench the environment applies to the tool, in wrench_frame")]
    pub wrench: Wrench,
    /// A [`Frame`] code.
    #[describe(about = "Frame code", code = Frame::CODE)]
    pub wrench_frame: u32,
    /// [`status`] bits.
    #[describe(about = "Status bits", flags = status::FLAGS)]
    pub status: u32,
    /// The `seq` of the command applied during the previous cycle (`u64::MAX` if none).
    #[describe(
        about = "seq of the command applied in the previous cycle, -1 if none",
        seq_or_none
    )]
    pub applied_command_seq: u64,
    /// Cycles in which no fresh command was available so the plant held still.
    #[describe(about = "Cycles held for want of a fresh command")]
    pub commands_missed: u64,
    /// Commands that were clamped to the velocity limits.
    #[describe(about = "Commands clamped to the limits")]
    pub commands_clamped: u64,
    /// Commands rejected for non-finite values or unknown codes.
    #[describe(about = "Commands rejected as invalid")]
    pub commands_rejected: u64,
    /// Commands clamped to the protective workspace box.
    #[describe(about = "Commands clamped to the workspace box")]
    pub workspace_clamped: u64,
    /// The protective stop in force (latched), if any.
    #[describe(about = "The protective stop in force, if any")]
    pub protective_stop: ProtectiveStop,
    /// `CLOCK_MONOTONIC` when the plant published this state, ns (0: not stamped). The clock
    /// is system-wide, so a receiver's own reading minus this is the hop's latency.
    #[describe(local)]
    pub sent_ns: u64,
}

/// Flags of [`TwistCommand::flags`].
pub mod command_flags {
    use crate::describe::{Flag, Flags};

    /// The controller asks the plant to hold still (the twist is zero).
    pub const HOLD: u32 = 1 << 0;

    /// Every bit by name, for the forms of a message.
    pub const FLAGS: Flags = Flags {
        group: None,
        bits: &[Flag {
            name: "hold",
            bit: HOLD,
            about: "The controller asks the plant to hold still",
        }],
    };
}

/// The controller's answer to one [`RobotState`].
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Described)]
#[type_name("pushstack.TwistCommand.v6")]
#[describe(about = "The controller's answer to one state")]
pub struct TwistCommand {
    /// Command number, +1 per command.
    #[describe(about = "Command number, +1 per command")]
    pub seq: u64,
    /// `seq` of the state this command was computed from.
    #[describe(about = "seq of the state it was computed from")]
    pub answers_state: u64,
    /// `seq` of the [`ActionCommand`] being executed (0 before the first).
    #[describe(about = "seq of the action being executed")]
    pub action_seq: u64,
    /// Desired TCP velocity, expressed in `frame`.
    #[describe(about = "Desired TCP velocity, in frame")]
    pub twist: Twist,
    /// A [`Frame`] code.
    #[describe(about = "Frame code", code = Frame::CODE)]
    pub frame: u32,
    /// [`command_flags`] bits.
    #[describe(about = "Command flag bits", flags = command_flags::FLAGS)]
    pub flags: u32,
    /// `CLOCK_MONOTONIC` when the controller received the state it answers, ns (0: not
    /// stamped). With [`RobotState::sent_ns`] and [`TwistCommand::sent_ns`] the plant can split
    /// every cycle into hops and compute time without any logging on the way.
    #[describe(local)]
    pub state_received_ns: u64,
    /// `CLOCK_MONOTONIC` when the controller sent this command, ns (0: not stamped).
    #[describe(local)]
    pub sent_ns: u64,
}

/// The atomic actions of the state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ActionKind {
    /// Hold still; the controller idles.
    Idle = 0,
    /// Move down until the support surface is felt.
    Reach = 1,
    /// Slide along the support toward the object until it is felt.
    Translate = 2,
    /// Push the object by an admittance law, aligning by torque, for a distance.
    Push = 3,
    /// Lift off until all contact is released and the height is gained.
    Disconnect = 4,
    /// Move straight up by a height, whatever is touched.
    Raise = 5,
    /// Turn about the vertical axis by an angle.
    Reorient = 6,
}

impl ActionKind {
    /// Lower-case name as used in task files and logs.
    pub fn name(self) -> &'static str {
        match self {
            ActionKind::Idle => "idle",
            ActionKind::Reach => "reach",
            ActionKind::Translate => "translate",
            ActionKind::Push => "push",
            ActionKind::Disconnect => "disconnect",
            ActionKind::Raise => "raise",
            ActionKind::Reorient => "reorient",
        }
    }

    /// An action code's readable names, for the forms of a message.
    pub const CODE: Code = Code {
        name_about: "Action name",
        name: |code| ActionKind::try_from(code).ok().map(ActionKind::name),
        in_tables: true,
    };
}

impl TryFrom<u32> for ActionKind {
    type Error = UnknownCode;
    fn try_from(code: u32) -> Result<Self, Self::Error> {
        Ok(match code {
            0 => ActionKind::Idle,
            1 => ActionKind::Reach,
            2 => ActionKind::Translate,
            3 => ActionKind::Push,
            4 => ActionKind::Disconnect,
            5 => ActionKind::Raise,
            6 => ActionKind::Reorient,
            _ => {
                return Err(UnknownCode {
                    what: "action",
                    code,
                })
            }
        })
    }
}

/// Flags of [`ActionCommand::flags`].
pub mod action_flags {
    use crate::describe::{Flag, Flags};

    /// Apply the torque-based alignment law `v_along = -k tau_z` during a push.
    pub const ALIGN: u32 = 1 << 0;
    /// Curved-gripper emulation, open loop: `omega_z = A sin(2 pi f t)` during a push.
    pub const OSCILLATE: u32 = 1 << 1;
    /// Curved-gripper emulation, closed loop: `omega_z = k_z tau_z` during a push.
    pub const YAW_FEEDBACK: u32 = 1 << 2;
    /// Drag instead of push: advance at the set speed while the z admittance presses down on
    /// top of the object (the clamped point push); contact means the pressing force.
    pub const DRAG: u32 = 1 << 3;

    /// The bits spelled out beside the word in a message's forms: so far the alignment only
    /// (the others are read from the word).
    pub const FLAGS: Flags = Flags {
        group: None,
        bits: &[Flag {
            name: "align",
            bit: ALIGN,
            about: "Torque-based alignment enabled",
        }],
    };
}

/// Parameters of one action, the flat wire form. Each kind reads the fields it needs, and a
/// field's meaning depends on the kind: [`crate::actions`] holds the typed view of each kind and
/// the one mapping to and from this record.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Described)]
#[type_name("pushstack.ActionParams.v6")]
pub struct ActionParams {
    /// Nominal speed of the action's main motion, m/s (reorient: turn rate, rad/s).
    #[describe(about = "Nominal speed of the main motion, m/s (reorient: rad/s)")]
    pub speed: f64,
    /// Force that ends the action (contact felt, or contact released below it), N.
    #[describe(about = "Force that ends the action, N")]
    pub end_force: f64,
    /// Distance that ends the action (push distance, lift height), m (reorient: turn angle,
    /// rad).
    #[describe(about = "Distance that ends the action, m (reorient: rad)")]
    pub distance: f64,
    /// Admittance reference along the push axis: the force the pusher aims to exert, N.
    #[describe(about = "Admittance force reference along the push axis, N")]
    pub push_force: f64,
    /// Admittance damping along the push axis, N·s/m.
    #[describe(about = "Admittance damping along the push axis, N·s/m")]
    pub push_damping: f64,
    /// Admittance reference along z while on the support: upward support force kept, N.
    #[describe(about = "Support force kept along z, N")]
    pub support_force: f64,
    /// Admittance damping along z, N·s/m.
    #[describe(about = "Admittance damping along z, N·s/m")]
    pub support_damping: f64,
    /// Alignment gain k in `v_along = -k tau_z`, (m/s)/(N·m).
    #[describe(about = "Alignment gain k in v = -k tau_z, (m/s)/(N·m)")]
    pub align_gain: f64,
    /// Alignment rate r in `v_along = -r tau_z / F_y` (the paper's law with its gain
    /// scheduled on the contact force: one rate for every object weight), 1/s; 0: the fixed
    /// gain `align_gain`.
    #[describe(about = "Alignment rate r in v = -r tau_z / F_y, 1/s (0: the fixed gain)")]
    pub align_rate: f64,
    /// Limit on the along-face alignment speed, m/s.
    #[describe(about = "Limit on the alignment speed, m/s")]
    pub align_speed_limit: f64,
    /// Force below which object contact counts as lost during a push, N.
    #[describe(about = "Force below which contact counts as lost, N")]
    pub lost_force: f64,
    /// How long object contact may stay below `lost_force` before the push fails, s.
    #[describe(about = "How long contact may stay lost, s")]
    pub lost_time: f64,
    /// Push-speed regulation: the contact lever arm `|tau_z / F_y|` at which the push stops,
    /// m (0: no regulation).
    #[describe(about = "Lever arm at which the push stops, m")]
    pub regulation_lever: f64,
    /// Alignment deadband as a lever arm: `|tau_z| <= align_deadband * |F_y|` commands no
    /// alignment, m.
    #[describe(about = "Alignment deadband as a lever arm, m")]
    pub align_deadband: f64,
    /// Curved-gripper emulation: amplitude A of the open-loop `omega_z`, and the limit of the
    /// closed loop's, rad/s.
    #[describe(
        about = "Curved-gripper emulation: amplitude (open loop) or limit (closed loop) of omega_z, rad/s"
    )]
    pub yaw_amplitude: f64,
    /// Curved-gripper emulation, open loop: frequency f, Hz.
    #[describe(about = "Curved-gripper emulation, open loop: frequency, Hz")]
    pub yaw_frequency: f64,
    /// Curved-gripper emulation, closed loop: gain k_z, (rad/s)/(N·m).
    #[describe(about = "Curved-gripper emulation, closed loop: gain k_z, (rad/s)/(N·m)")]
    pub yaw_gain: f64,
    /// Sensor calibration at the start of the action, s (0: none). Reach zeroes all six
    /// offsets in free air; translate zeroes the torque about z while pressing on the support.
    #[describe(about = "Sensor calibration at the start of the action, s (0: none)")]
    pub calibration_time: f64,
    /// Plant time after which the action fails, s.
    #[describe(about = "Plant time after which the action fails, s")]
    pub timeout: f64,
    /// Cut-off of the first-order low-pass the controller applies to the measured wrench
    /// before contact detection and the control laws, Hz (0: unfiltered).
    #[describe(about = "Cut-off of the controller's wrench low-pass, Hz (0: unfiltered)")]
    pub wrench_filter_hz: f64,
}

/// The supervisor's order to start one action.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Described)]
#[type_name("pushstack.ActionCommand.v6")]
#[describe(about = "The order to start one action")]
pub struct ActionCommand {
    /// Action number, +1 per action, starting at 1.
    #[describe(about = "Action number, +1 per action, from 1")]
    pub seq: u64,
    /// An [`ActionKind`] code.
    #[describe(about = "Action code", code = ActionKind::CODE)]
    pub kind: u32,
    /// [`action_flags`] bits.
    #[describe(about = "Action flag bits", flags = action_flags::FLAGS)]
    pub flags: u32,
    /// The parameters.
    #[describe(about = "Parameters of the action")]
    pub params: ActionParams,
}

/// How an action ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum ActionOutcome {
    /// The controller has started the action.
    Started = 0,
    /// The sub-goal was reached.
    Done = 1,
    /// The action failed (see the reason code).
    Failed = 2,
}

impl ActionOutcome {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            ActionOutcome::Started => "started",
            ActionOutcome::Done => "done",
            ActionOutcome::Failed => "failed",
        }
    }

    /// An outcome code's readable names, for the forms of a message.
    pub const CODE: Code = Code {
        name_about: "started, done, failed or unknown",
        name: |code| ActionOutcome::try_from(code).ok().map(ActionOutcome::name),
        in_tables: false,
    };
}

impl TryFrom<u32> for ActionOutcome {
    type Error = UnknownCode;
    fn try_from(code: u32) -> Result<Self, Self::Error> {
        Ok(match code {
            0 => ActionOutcome::Started,
            1 => ActionOutcome::Done,
            2 => ActionOutcome::Failed,
            _ => {
                return Err(UnknownCode {
                    what: "outcome",
                    code,
                })
            }
        })
    }
}

/// Why an action ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum EndReason {
    /// Not ended.
    None = 0,
    /// The support surface was felt (force along z over the threshold).
    SupportContact = 1,
    /// The object was felt (force against the push direction over the threshold).
    ObjectContact = 2,
    /// The push distance was covered.
    DistanceReached = 3,
    /// All contact released and the height gained.
    ContactReleased = 4,
    /// Object contact was lost during a push.
    ContactLost = 5,
    /// The action's timeout passed.
    Timeout = 6,
    /// The state input went stale or carried invalid values.
    BadInput = 7,
    /// The height was gained.
    HeightReached = 8,
    /// The turn was completed.
    AngleReached = 9,
}

impl EndReason {
    /// Human-readable description.
    pub fn describe(self) -> &'static str {
        match self {
            EndReason::None => "not ended",
            EndReason::SupportContact => "support contact",
            EndReason::ObjectContact => "object contact",
            EndReason::DistanceReached => "push distance reached",
            EndReason::ContactReleased => "contact released",
            EndReason::ContactLost => "object contact lost",
            EndReason::Timeout => "timeout",
            EndReason::BadInput => "invalid or stale state input",
            EndReason::HeightReached => "height reached",
            EndReason::AngleReached => "angle reached",
        }
    }

    /// An end reason code's readable names, for the forms of a message.
    pub const CODE: Code = Code {
        name_about: "End reason in words",
        name: |code| EndReason::try_from(code).ok().map(EndReason::describe),
        in_tables: true,
    };
}

impl TryFrom<u32> for EndReason {
    type Error = UnknownCode;
    fn try_from(code: u32) -> Result<Self, Self::Error> {
        Ok(match code {
            0 => EndReason::None,
            1 => EndReason::SupportContact,
            2 => EndReason::ObjectContact,
            3 => EndReason::DistanceReached,
            4 => EndReason::ContactReleased,
            5 => EndReason::ContactLost,
            6 => EndReason::Timeout,
            7 => EndReason::BadInput,
            8 => EndReason::HeightReached,
            9 => EndReason::AngleReached,
            _ => {
                return Err(UnknownCode {
                    what: "end reason",
                    code,
                })
            }
        })
    }
}

/// The controller's report on an action: sent when it starts and when it ends.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Described)]
#[type_name("pushstack.ActionStatus.v6")]
#[describe(about = "The start or end of an action")]
pub struct ActionStatus {
    /// `seq` of the action reported on.
    #[describe(about = "seq of the action reported on")]
    pub action_seq: u64,
    /// `seq` of the state at which this happened.
    #[describe(about = "seq of the state at which it happened")]
    pub state_seq: u64,
    /// An [`ActionOutcome`] code.
    #[describe(about = "Outcome code", code = ActionOutcome::CODE)]
    pub outcome: u32,
    /// An [`EndReason`] code.
    #[describe(about = "End reason code", code = EndReason::CODE)]
    pub reason: u32,
    /// Largest |F| seen during the action, N.
    #[describe(about = "Largest |F| during the action, N")]
    pub max_force: f64,
    /// Largest |tau_z| seen during the action, N·m.
    #[describe(about = "Largest |tau_z| during the action, N·m")]
    pub max_torque_z: f64,
    /// Distance the TCP travelled in the plane during the action, m.
    #[describe(about = "Distance travelled in the plane, m")]
    pub travelled: f64,
    /// Times a push's torque alignment switched between resting and sliding: a measure of
    /// chatter (tens per push are normal, thousands are not).
    #[describe(about = "Times the alignment switched between resting and sliding")]
    pub align_switches: u32,
    /// Keeps the layout explicit.
    #[describe(padding)]
    pub reserved: u32,
    /// What exactly went wrong, for failures: ASCII, NUL-padded (e.g. the field that carried
    /// a non-finite value). Read it with [`ActionStatus::detail`].
    #[describe(about = "What exactly went wrong, for failures (may be empty)")]
    pub detail: [u8; 32],
}

impl ActionStatus {
    /// The detail text (empty if none).
    pub fn detail(&self) -> &str {
        describe::text(&self.detail)
    }

    /// Set the detail text, cut to 32 bytes at a character boundary.
    pub fn set_detail(&mut self, text: &str) {
        describe::set_text(&mut self.detail, text);
    }
}

/// What an operator outside the stack may ask of it: to hold and end the task, always; to
/// start it, only where the robot file allows it. Nothing from outside steers the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum RequestKind {
    /// Hold the robot still and end the task.
    Hold = 1,
    /// Start the task a stack is waiting with: heard only when the robot file allows it
    /// (`ros2.start_from_ros2`), and only once.
    Start = 2,
}

impl RequestKind {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            RequestKind::Hold => "hold",
            RequestKind::Start => "start",
        }
    }

    /// A request code's readable names, for the forms of a message.
    pub const CODE: Code = Code {
        name_about: "hold, start or unknown",
        name: |code| RequestKind::try_from(code).ok().map(RequestKind::name),
        in_tables: true,
    };
}

impl TryFrom<u32> for RequestKind {
    type Error = UnknownCode;
    fn try_from(code: u32) -> Result<Self, Self::Error> {
        match code {
            1 => Ok(RequestKind::Hold),
            2 => Ok(RequestKind::Start),
            _ => Err(UnknownCode {
                what: "request",
                code,
            }),
        }
    }
}

/// A request from outside the stack (a ROS 2 node), relayed to the supervisor by a bridge.
/// The supervisor acts on it through the controller, so that it reaches the robot through
/// the plant's command gate like every other command.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Described)]
#[type_name("pushstack.OperatorRequest.v6")]
#[describe(about = "A request from outside the stack")]
pub struct OperatorRequest {
    /// Request number, +1 per request, from 1.
    #[describe(about = "Request number, +1 per request, from 1")]
    pub seq: u64,
    /// The `seq` of the newest robot state the bridge had seen when the request came.
    #[describe(about = "seq of the newest state seen when the request came")]
    pub state_seq: u64,
    /// A [`RequestKind`] code.
    #[describe(about = "Request code", code = RequestKind::CODE)]
    pub kind: u32,
    /// Keeps the layout explicit.
    #[describe(padding)]
    pub reserved: u32,
    /// Where it came from (`ros2 /pushstack/stop`): ASCII, NUL-padded. Read it with
    /// [`OperatorRequest::source`].
    #[describe(about = "Where the request came from")]
    pub source: [u8; 32],
}

impl OperatorRequest {
    /// Where it came from.
    pub fn source(&self) -> &str {
        describe::text(&self.source)
    }

    /// Set where it came from, cut to 32 bytes at a character boundary.
    pub fn set_source(&mut self, text: &str) {
        describe::set_text(&mut self.source, text);
    }
}

/// Most objects a scene may hold (ground truth carries a fixed array).
pub const MAX_OBJECTS: usize = 16;

/// Ground-truth object poses, published by a simulated plant only.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Described)]
#[type_name("pushstack.ObjectPoses.v6")]
#[describe(about = "Ground-truth object poses")]
pub struct ObjectPoses {
    /// The `seq` of the robot state of the same cycle.
    #[describe(about = "seq of the robot state of the same cycle")]
    pub seq: u64,
    /// Plant time, ns.
    #[describe(about = "Plant time, ns")]
    pub stamp_ns: u64,
    /// How many entries of `poses` are valid, in scene order.
    #[describe(about = "Number of objects")]
    pub count: u32,
    /// Keeps the layout explicit.
    #[describe(padding)]
    pub reserved: u32,
    /// World-frame poses of the objects.
    #[describe(
        about = "World-frame poses of the objects, in scene order",
        item = "Pose of one object",
        len = count
    )]
    pub poses: [Pose; MAX_OBJECTS],
}

/// Health of the link between a hardware driver and the robot controller (FRI), published by
/// the driver once per cycle.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Described)]
#[type_name("pushstack.LinkDiagnostics.v6")]
#[describe(about = "Health of the robot link")]
pub struct LinkDiagnostics {
    /// The `seq` of the robot state of the same cycle.
    #[describe(about = "seq of the robot state of the same cycle")]
    pub seq: u64,
    /// Driver time, ns since the driver started.
    #[describe(about = "Driver time, ns since the driver started")]
    pub stamp_ns: u64,
    /// Interface state as the robot controller reports it (FRI: 1 monitor, 2 command).
    #[describe(about = "Interface state (FRI: 1 monitor, 2 command)")]
    pub state: u32,
    /// Link quality as reported (FRI: 0 unacceptable, 1 bad, 2 ok, 3 perfect).
    #[describe(about = "Link quality (FRI: 0 unacceptable .. 3 perfect)")]
    pub quality: u32,
    /// Fraction of the last 100 packets answered in time.
    #[describe(about = "Fraction of the last 100 packets answered in time")]
    pub answer_rate: f64,
    /// Mean answer latency over the last 100 packets, s.
    #[describe(about = "Mean answer latency, s")]
    pub latency: f64,
    /// Latency jitter over the last 100 packets, s.
    #[describe(about = "Latency jitter, s")]
    pub jitter: f64,
    /// Packets missed since the link came up.
    #[describe(about = "Packets missed since the link came up")]
    pub misses: u64,
    /// Datagrams received that failed to decode (counted and ignored).
    #[describe(about = "Datagrams that failed to decode")]
    pub malformed: u64,
    /// Datagrams from hosts other than the robot controller (counted and dropped unanswered).
    #[describe(about = "Datagrams from hosts other than the robot controller, dropped")]
    pub foreign: u64,
    /// Cycles in which the driver held still for want of a fresh twist command.
    #[describe(about = "Cycles held for want of a fresh command")]
    pub commands_missed: u64,
    /// The TCP the driver commands in this cycle, in the world frame: the frame it integrates
    /// the admitted twists into while the robot controller executes its commands (the desired
    /// TCP in joint mode), the mirrored measured one otherwise.
    #[describe(
        about = "TCP commanded this cycle, world frame (the mirrored one while not commanding)"
    )]
    pub commanded_tcp: Pose,
    /// Why the robot controller last left command mode, as a driver-specific code (0: never).
    #[describe(about = "Why command mode was last left (0: never)")]
    pub last_fallback: u32,
    /// Keeps the layout explicit.
    #[describe(padding)]
    pub reserved: u32,
}

/// The arm's joints as the robot controller reports them, published by a hardware driver once
/// per cycle. Joints are in chain order from the base (FRI's joint arrays).
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend, Described)]
#[type_name("pushstack.JointState.v6")]
#[describe(about = "The arm's joints as the robot controller reports them")]
pub struct JointState {
    /// The `seq` of the robot state of the same cycle.
    #[describe(about = "seq of the robot state of the same cycle")]
    pub seq: u64,
    /// Driver time, ns since the driver started.
    #[describe(about = "Driver time, ns since the driver started")]
    pub stamp_ns: u64,
    /// Measured joint positions, rad (FRI: `msrJntPos`).
    #[describe(about = "Measured joint positions", unit = "rad", axes = JOINTS7)]
    pub position: [f64; 7],
    /// The joint setpoint the robot controller applies, rad: its interpolator's command plus
    /// FRI's offset (FRI: `cmdJntPos + cmdJntPosFriOffset`), which a remote that does not
    /// command mirrors.
    #[describe(
        about = "Joint setpoint the robot controller applies (interpolator plus FRI offset)",
        unit = "rad",
        axes = JOINTS7
    )]
    pub commanded_position: [f64; 7],
    /// Measured joint torques, N·m (FRI: `msrJntTrq`).
    #[describe(about = "Measured joint torques", unit = "N·m", axes = JOINTS7)]
    pub torque: [f64; 7],
    /// External joint torques as the robot controller estimates them, N·m (FRI:
    /// `estExtJntTrq`).
    #[describe(about = "Estimated external joint torques", unit = "N·m", axes = JOINTS7)]
    pub external_torque: [f64; 7],
}

/// Every topic name of one stack instance. Each stack picks a fresh instance name at launch so
/// that two stacks on one machine never see each other.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topics {
    /// The instance prefix, e.g. `pushstack/1234-5`.
    pub prefix: String,
}

impl Topics {
    /// Topics under `pushstack/<instance>`.
    pub fn new(instance: &str) -> Self {
        Self {
            prefix: format!("pushstack/{instance}"),
        }
    }
    fn name(&self, leaf: &str) -> String {
        format!("{}/{leaf}", self.prefix)
    }
    /// [`RobotState`], plant → all.
    pub fn robot_state(&self) -> String {
        self.name("robot_state")
    }
    /// [`TwistCommand`], controller → plant.
    pub fn twist_command(&self) -> String {
        self.name("twist_command")
    }
    /// [`ActionCommand`], supervisor → controller.
    pub fn action_command(&self) -> String {
        self.name("action_command")
    }
    /// [`ActionStatus`], controller → supervisor.
    pub fn action_status(&self) -> String {
        self.name("action_status")
    }
    /// [`OperatorRequest`], a bridge → supervisor.
    pub fn operator_request(&self) -> String {
        self.name("operator_request")
    }
    /// [`ObjectPoses`], simulated plant → supervisor.
    pub fn object_poses(&self) -> String {
        self.name("object_poses")
    }
    /// [`LinkDiagnostics`], hardware driver → all.
    pub fn link_diagnostics(&self) -> String {
        self.name("link_diagnostics")
    }
    /// [`JointState`], hardware driver → all.
    pub fn joint_state(&self) -> String {
        self.name("joint_state")
    }
    /// The event service that wakes the subscribers of `topic`.
    pub fn event_of(topic: &str) -> String {
        format!("{topic}/event")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::describe::{Entries, Record, Shape};
    use std::mem::{align_of, offset_of, size_of};

    // The layouts are part of the inter-process contract: a change must be deliberate and
    // bump LAYOUT_VERSION together with the type names.
    #[test]
    fn layouts_are_as_documented() {
        assert_eq!(size_of::<Pose>(), 56);
        assert_eq!(size_of::<Twist>(), 48);
        assert_eq!(size_of::<Wrench>(), 48);
        assert_eq!(size_of::<ProtectiveStop>(), 24);
        assert_eq!(
            size_of::<RobotState>(),
            16 + 56 + 48 + 48 + 8 + 32 + 8 + 24 + 8
        );
        assert_eq!(offset_of!(RobotState, protective_stop), 216);
        assert_eq!(offset_of!(RobotState, sent_ns), 240);
        assert_eq!(offset_of!(RobotState, tcp_pose), 16);
        assert_eq!(offset_of!(RobotState, wrench), 120);
        assert_eq!(offset_of!(RobotState, wrench_frame), 168);
        assert_eq!(size_of::<TwistCommand>(), 24 + 48 + 8 + 16);
        assert_eq!(offset_of!(TwistCommand, state_received_ns), 80);
        assert_eq!(offset_of!(TwistCommand, sent_ns), 88);
        assert_eq!(size_of::<ActionParams>(), 20 * 8);
        assert_eq!(size_of::<ActionCommand>(), 16 + 160);
        assert_eq!(size_of::<ActionStatus>(), 24 + 24 + 8 + 32);
        assert_eq!(size_of::<ObjectPoses>(), 24 + 56 * MAX_OBJECTS);
        assert_eq!(size_of::<LinkDiagnostics>(), 16 + 8 + 24 + 32 + 56 + 8);
        assert_eq!(size_of::<OperatorRequest>(), 16 + 8 + 32);
        assert_eq!(size_of::<JointState>(), 16 + 4 * 7 * 8);
        assert_eq!(offset_of!(JointState, position), 16);
        assert_eq!(offset_of!(JointState, commanded_position), 72);
        assert_eq!(offset_of!(JointState, torque), 128);
        assert_eq!(offset_of!(JointState, external_torque), 184);
        for align in [
            align_of::<RobotState>(),
            align_of::<TwistCommand>(),
            align_of::<ActionCommand>(),
            align_of::<ActionStatus>(),
            align_of::<ObjectPoses>(),
            align_of::<LinkDiagnostics>(),
            align_of::<JointState>(),
        ] {
            assert_eq!(align, 8);
        }
    }

    /// Every message and every part of one, with its size.
    fn records() -> [(&'static Record, usize); 12] {
        [
            (RobotState::RECORD, size_of::<RobotState>()),
            (TwistCommand::RECORD, size_of::<TwistCommand>()),
            (ActionCommand::RECORD, size_of::<ActionCommand>()),
            (ActionStatus::RECORD, size_of::<ActionStatus>()),
            (ObjectPoses::RECORD, size_of::<ObjectPoses>()),
            (LinkDiagnostics::RECORD, size_of::<LinkDiagnostics>()),
            (OperatorRequest::RECORD, size_of::<OperatorRequest>()),
            (JointState::RECORD, size_of::<JointState>()),
            (Pose::RECORD, size_of::<Pose>()),
            (Twist::RECORD, size_of::<Twist>()),
            (Wrench::RECORD, size_of::<Wrench>()),
            (ActionParams::RECORD, size_of::<ActionParams>()),
        ]
    }

    /// The size a field's shape implies.
    fn shape_size(shape: Shape) -> usize {
        match shape {
            Shape::U32 => 4,
            Shape::U64 | Shape::F64 => 8,
            Shape::Components(c) => 8 * c.names.len(),
            Shape::Text { capacity } => capacity,
            Shape::Part(record) => record.size,
            Shape::Parts {
                record, capacity, ..
            } => record.size * capacity,
        }
    }

    // The description is the whole message: its fields cover the layout byte for byte, with no
    // gap a form could miss (a CDR writer walks exactly these), and each shape has its size.
    #[test]
    fn every_message_is_described_byte_for_byte() {
        for (record, size) in records() {
            assert_eq!(record.size, size, "{}", record.name);
            let mut end = 0;
            for field in record.fields {
                assert_eq!(
                    field.offset, end,
                    "{}.{} leaves a gap",
                    record.name, field.name
                );
                assert_eq!(
                    field.size,
                    shape_size(field.shape),
                    "{}.{}",
                    record.name,
                    field.name
                );
                end = field.offset + field.size;
            }
            assert_eq!(end, size, "{} ends in padding", record.name);
        }
    }

    #[test]
    fn every_recorded_field_says_what_it_means() {
        for (record, _) in records() {
            for field in record.fields.iter().filter(|f| f.role.recorded()) {
                assert!(!field.about.is_empty(), "{}.{}", record.name, field.name);
                if let Shape::Parts {
                    counted_by: Some(count),
                    ..
                } = field.shape
                {
                    // The JSON reader cuts the count to the entries it read: it comes first.
                    let position = |name| record.fields.iter().position(|f| f.name == name);
                    let counter = position(count).expect("the count is a field");
                    assert!(counter < position(field.name).unwrap());
                    assert!(matches!(record.fields[counter].shape, Shape::U32));
                }
            }
        }
    }

    #[test]
    fn a_state_has_these_leaves() {
        let mut names = Vec::new();
        describe::leaves(&RobotState::default(), Entries::Valid, &mut |path, _, _| {
            names.push(path.dotted())
        });
        let axes = |prefix: &str, axes: &[&str]| -> Vec<String> {
            axes.iter().map(|a| format!("{prefix}.{a}")).collect()
        };
        let mut expected = vec!["seq".to_string(), "stamp_ns".to_string()];
        expected.extend(axes("tcp_pose.position", &["x", "y", "z"]));
        expected.extend(axes("tcp_pose.orientation", &["x", "y", "z", "w"]));
        for part in [
            "tcp_twist.linear",
            "tcp_twist.angular",
            "wrench.force",
            "wrench.torque",
        ] {
            expected.extend(axes(part, &["x", "y", "z"]));
        }
        for name in [
            "wrench_frame",
            "status",
            "applied_command_seq",
            "commands_missed",
            "commands_clamped",
            "commands_rejected",
            "workspace_clamped",
            "protective_stop.axis",
            "protective_stop.value",
            "protective_stop.limit",
        ] {
            expected.push(name.to_string());
        }
        assert_eq!(names, expected);
    }

    #[test]
    fn a_joint_state_has_seven_named_joints_per_array() {
        let mut names = Vec::new();
        let joints = JointState {
            torque: [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0],
            ..Default::default()
        };
        let mut torques = Vec::new();
        describe::leaves(&joints, Entries::Valid, &mut |path, field, leaf| {
            names.push(path.dotted());
            if let (describe::Leaf::F64(v), "torque") = (leaf, field.name) {
                assert_eq!(field.unit, "N·m");
                torques.push(v);
            }
        });
        let mut expected = vec!["seq".to_string(), "stamp_ns".to_string()];
        for array in [
            "position",
            "commanded_position",
            "torque",
            "external_torque",
        ] {
            expected.extend((1..=7).map(|a| format!("{array}.a{a}")));
        }
        assert_eq!(names, expected);
        assert_eq!(torques, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0]);
        let position = &JointState::RECORD.fields[2];
        assert!(matches!(position.shape, Shape::Components(c) if c.title == "Joints7"));
    }

    #[test]
    fn codes_and_flags_name_what_the_enumerations_know() {
        assert_eq!(Frame::CODE.name_of(1), "tool");
        assert_eq!(ActionKind::CODE.known().count(), 7);
        assert_eq!(EndReason::CODE.known().count(), 10);
        assert_eq!(ActionOutcome::CODE.name_of(2), "failed");
        let bits: u32 = status::FLAGS.bits.iter().map(|f| f.bit).sum();
        assert_eq!(bits, (status::ANSWER_MISSED << 1) - 1);
    }

    #[test]
    fn type_names_carry_the_layout_version() {
        // SAFETY: type_name only returns a static string.
        let names = unsafe {
            [
                RobotState::type_name(),
                TwistCommand::type_name(),
                ActionCommand::type_name(),
                ActionStatus::type_name(),
                ObjectPoses::type_name(),
                LinkDiagnostics::type_name(),
                JointState::type_name(),
            ]
        };
        for name in names {
            assert!(name.starts_with("pushstack."), "{name}");
            assert!(name.ends_with(&format!(".v{LAYOUT_VERSION}")), "{name}");
        }
    }

    #[test]
    fn codes_round_trip_and_unknown_codes_are_rejected() {
        for kind in [
            ActionKind::Idle,
            ActionKind::Reach,
            ActionKind::Translate,
            ActionKind::Push,
            ActionKind::Disconnect,
            ActionKind::Raise,
            ActionKind::Reorient,
        ] {
            assert_eq!(ActionKind::try_from(kind as u32), Ok(kind));
        }
        assert!(ActionKind::try_from(99).is_err());
        assert_eq!(Frame::try_from(1), Ok(Frame::Tool));
        let err = Frame::try_from(7).unwrap_err();
        assert_eq!(err.to_string(), "unknown frame code 7");
        for code in 0..10 {
            assert_eq!(EndReason::try_from(code).map(|r| r as u32), Ok(code));
        }
        assert!(EndReason::try_from(10).is_err());
        assert!(ActionOutcome::try_from(3).is_err());
    }

    #[test]
    fn status_detail_round_trips_and_is_cut_safely() {
        let mut s = ActionStatus::default();
        assert_eq!(s.detail(), "");
        s.set_detail("wrench.torque");
        assert_eq!(s.detail(), "wrench.torque");
        s.set_detail(&"é".repeat(40));
        assert_eq!(s.detail(), "é".repeat(16));
    }

    #[test]
    fn topics_live_under_the_instance_prefix() {
        let a = Topics::new("a");
        let b = Topics::new("b");
        assert_eq!(a.robot_state(), "pushstack/a/robot_state");
        assert_eq!(a.joint_state(), "pushstack/a/joint_state");
        assert_ne!(a.twist_command(), b.twist_command());
        assert_eq!(
            Topics::event_of(&a.robot_state()),
            "pushstack/a/robot_state/event"
        );
    }
}
