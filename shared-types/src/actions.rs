//! The actions in typed form: one struct per action kind whose fields say what they mean, and
//! the one mapping between them and the flat wire form.
//!
//! On the wire every kind shares one `#[repr(C)]` record, [`ActionParams`], plus the
//! [`action_flags`] bits, and a field means different things per kind (`distance` is a push
//! distance, a lift height or a turn angle; `speed` is m/s or rad/s). Only this module knows
//! which wire field carries which parameter: [`ActionOrder::command`] writes the wire form and
//! [`ActionOrder::try_from`] reads it back, refusing what no kind could mean. Everything else
//! (the task file, the supervisor, the controller) works with the typed views.
//!
//! The task file reads the same structs (see [`crate::schema::Action`]), so their serde
//! defaults are the defaults of the task file. Only the reorient action is written differently
//! there, in degrees ([`ReorientDegrees`]), and turned into radians once.

use serde::{Deserialize, Serialize};

use crate::messages::{action_flags, ActionCommand, ActionKind, ActionParams, UnknownCode};

/// Move down until the support is felt.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReachParams {
    /// Descent speed, m/s.
    #[serde(default = "d_reach_speed")]
    pub speed: f64,
    /// Upward force that counts as support contact, N.
    #[serde(default = "d_contact_force")]
    pub contact_force: f64,
    /// Before descending, hold still in free air for this long and zero the sensor's
    /// offsets (all six components), s (0: no calibration).
    #[serde(default = "d_calibration_time")]
    pub calibrate: f64,
    /// s.
    #[serde(default = "d_action_timeout")]
    pub timeout: f64,
}

/// Slide along the support in the push direction until the object is felt.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TranslateParams {
    /// m/s.
    #[serde(default = "d_translate_speed")]
    pub speed: f64,
    /// Force against the push direction that counts as object contact, N.
    #[serde(default = "d_object_force")]
    pub contact_force: f64,
    /// Support force kept by the z admittance, N.
    #[serde(default = "d_support_force")]
    pub support_force: f64,
    /// N·s/m.
    #[serde(default = "d_support_damping")]
    pub support_damping: f64,
    /// Before sliding, press on the support for this long and zero the torque about z
    /// (the support alone exerts none), s (0: no calibration).
    #[serde(default = "d_calibration_time")]
    pub calibrate: f64,
    /// s.
    #[serde(default = "d_action_timeout")]
    pub timeout: f64,
}

/// Push by admittance along the push direction, aligning by torque, for a distance.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PushParams {
    /// Distance to cover along the push direction, m.
    pub distance: f64,
    /// Admittance reference force along the push direction, N.
    #[serde(default = "d_push_force")]
    pub push_force: f64,
    /// N·s/m.
    #[serde(default = "d_push_damping")]
    pub push_damping: f64,
    /// Largest push speed, m/s.
    #[serde(default = "d_push_speed")]
    pub max_speed: f64,
    /// Apply the alignment law.
    #[serde(default = "d_true")]
    pub align: bool,
    /// The paper's alignment gain k in `v = -k tau_z`, (m/s)/(N·m).
    #[serde(default = "d_align_gain")]
    pub align_gain: f64,
    /// The alignment's rate r in `v = -r tau_z / F_y`, 1/s: the gain scheduled on the contact
    /// force, so that the tool slides across a light object's face as decisively as across a
    /// heavy one's (a fixed gain creeps across a light one, dragging it sideways). 0 (the
    /// default): the fixed gain `align_gain`.
    #[serde(default)]
    pub align_rate: f64,
    /// Alignment deadband as a lever arm: no alignment while `|tau_z / F_y|` is below it, m.
    #[serde(default = "d_align_deadband")]
    pub align_deadband: f64,
    /// Push-speed regulation while aligning: the contact lever arm `|tau_z / F_y|` at which
    /// the push stops, m (0 disables it).
    #[serde(default = "d_regulation_lever")]
    pub regulation_lever: f64,
    /// m/s.
    #[serde(default = "d_align_speed_limit")]
    pub align_speed_limit: f64,
    /// N.
    #[serde(default = "d_support_force")]
    pub support_force: f64,
    /// N·s/m.
    #[serde(default = "d_support_damping")]
    pub support_damping: f64,
    /// Object contact below this force counts as lost, N (0: not judged, for objects too
    /// light to be felt).
    #[serde(default = "d_lost_force")]
    pub lost_force: f64,
    /// How long contact may stay lost before the push fails, s.
    #[serde(default = "d_lost_time")]
    pub lost_time: f64,
    /// `push` (admittance against the object's face) or `drag` (the clamped point push:
    /// advance at `max_speed` while pressing down on top of the object with
    /// `support_force`).
    #[serde(default)]
    pub mode: PushMode,
    /// Curved-gripper emulation: `none`, `oscillate` (open loop, `omega_z = A sin(2 pi f
    /// t)`) or `torque` (closed loop, `omega_z = k_z tau_z`).
    #[serde(default)]
    pub yaw: YawMode,
    /// A of the oscillation, rad/s; also the largest yaw rate of the closed loop.
    #[serde(default = "d_yaw_amplitude")]
    pub yaw_amplitude: f64,
    /// f of the oscillation, Hz (the default makes it `0.2 sin t`).
    #[serde(default = "d_yaw_frequency")]
    pub yaw_frequency: f64,
    /// k_z of the closed loop, (rad/s)/(N·m).
    #[serde(default = "d_yaw_gain")]
    pub yaw_gain: f64,
    /// s.
    #[serde(default = "d_push_timeout")]
    pub timeout: f64,
}

/// How a push moves along the push direction.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PushMode {
    /// Admittance against the object's face.
    #[default]
    Push,
    /// Advance at a set speed while pressing down on top of the object.
    Drag,
}

/// Curved-gripper emulation during a push.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum YawMode {
    /// No yaw motion.
    #[default]
    None,
    /// Open loop: `omega_z = A sin(2 pi f t)`.
    Oscillate,
    /// Closed loop: `omega_z = k_z tau_z`.
    Torque,
}

/// Lift until every contact is released and the height is gained.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DisconnectParams {
    /// m/s.
    #[serde(default = "d_reach_speed")]
    pub speed: f64,
    /// Height to gain, m.
    #[serde(default = "d_lift")]
    pub height: f64,
    /// |F| below which contact counts as released, N.
    #[serde(default = "d_release_force")]
    pub release_force: f64,
    /// s.
    #[serde(default = "d_action_timeout")]
    pub timeout: f64,
}

/// Move straight up by a height.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RaiseParams {
    /// m/s.
    #[serde(default = "d_reach_speed")]
    pub speed: f64,
    /// m.
    pub height: f64,
    /// s.
    #[serde(default = "d_action_timeout")]
    pub timeout: f64,
}

/// Turn the tool about the vertical axis by an angle (positive: counter-clockwise seen from
/// above).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReorientParams {
    /// Turn rate, rad/s (its sign is ignored: the angle's sign gives the direction).
    pub rate: f64,
    /// Angle to turn, rad.
    pub angle: f64,
    /// s.
    pub timeout: f64,
}

/// The reorient action as a task file writes it: the angle in degrees. People think of turns
/// in degrees; the controller works in radians, so the conversion happens here, once, and the
/// file keeps the value as written (error messages quote it unchanged).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReorientDegrees {
    /// rad/s.
    #[serde(default = "d_turn_speed")]
    pub angular_speed: f64,
    /// Degrees.
    pub angle_deg: f64,
    /// s.
    #[serde(default = "d_action_timeout")]
    pub timeout: f64,
}

impl ReorientDegrees {
    /// The typed view, in radians.
    pub fn params(&self) -> ReorientParams {
        ReorientParams {
            rate: self.angular_speed,
            angle: self.angle_deg.to_radians(),
            timeout: self.timeout,
        }
    }
}

fn d_calibration_time() -> f64 {
    0.2
}
fn d_yaw_amplitude() -> f64 {
    0.2
}
fn d_yaw_frequency() -> f64 {
    1.0 / (2.0 * std::f64::consts::PI)
}
fn d_yaw_gain() -> f64 {
    2.0
}
fn d_turn_speed() -> f64 {
    0.2
}
fn d_reach_speed() -> f64 {
    0.02
}
fn d_contact_force() -> f64 {
    2.0
}
fn d_object_force() -> f64 {
    3.0
}
fn d_translate_speed() -> f64 {
    0.03
}
fn d_support_force() -> f64 {
    2.0
}
fn d_support_damping() -> f64 {
    400.0
}
fn d_push_force() -> f64 {
    15.0
}
fn d_push_damping() -> f64 {
    200.0
}
fn d_push_speed() -> f64 {
    0.04
}
fn d_true() -> bool {
    true
}
fn d_align_gain() -> f64 {
    1.0
}
fn d_regulation_lever() -> f64 {
    0.02
}
fn d_align_deadband() -> f64 {
    0.01
}
fn d_align_speed_limit() -> f64 {
    0.05
}
fn d_lost_force() -> f64 {
    1.0
}
fn d_lost_time() -> f64 {
    0.5
}
fn d_lift() -> f64 {
    0.05
}
fn d_release_force() -> f64 {
    0.5
}
fn d_action_timeout() -> f64 {
    20.0
}
fn d_push_timeout() -> f64 {
    60.0
}

/// One action with its typed parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ActionSpec {
    /// Hold still; the controller idles.
    Idle,
    /// See [`ReachParams`].
    Reach(ReachParams),
    /// See [`TranslateParams`].
    Translate(TranslateParams),
    /// See [`PushParams`].
    Push(PushParams),
    /// See [`DisconnectParams`].
    Disconnect(DisconnectParams),
    /// See [`RaiseParams`].
    Raise(RaiseParams),
    /// See [`ReorientParams`].
    Reorient(ReorientParams),
}

impl ActionSpec {
    /// The wire code of this kind.
    pub fn kind(&self) -> ActionKind {
        match self {
            ActionSpec::Idle => ActionKind::Idle,
            ActionSpec::Reach(_) => ActionKind::Reach,
            ActionSpec::Translate(_) => ActionKind::Translate,
            ActionSpec::Push(_) => ActionKind::Push,
            ActionSpec::Disconnect(_) => ActionKind::Disconnect,
            ActionSpec::Raise(_) => ActionKind::Raise,
            ActionSpec::Reorient(_) => ActionKind::Reorient,
        }
    }

    /// Plant time after which the action fails, s (None: idling never ends by itself).
    pub fn timeout(&self) -> Option<f64> {
        match self {
            ActionSpec::Idle => None,
            ActionSpec::Reach(p) => Some(p.timeout),
            ActionSpec::Translate(p) => Some(p.timeout),
            ActionSpec::Push(p) => Some(p.timeout),
            ActionSpec::Disconnect(p) => Some(p.timeout),
            ActionSpec::Raise(p) => Some(p.timeout),
            ActionSpec::Reorient(p) => Some(p.timeout),
        }
    }
}

/// The supervisor's order to start one action, in typed form: what an [`ActionCommand`]
/// carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActionOrder {
    /// Action number, +1 per action, starting at 1.
    pub seq: u64,
    /// What to do.
    pub action: ActionSpec,
    /// Cut-off of the first-order low-pass the controller applies to the measured wrench
    /// before contact detection and the control laws, Hz (0: unfiltered). A task-wide
    /// setting that travels with every action, so the controller needs no other input.
    pub wrench_filter_hz: f64,
}

/// An [`ActionCommand`] that no action could mean.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum InvalidAction {
    /// The kind code names no action.
    #[error(transparent)]
    UnknownKind(#[from] UnknownCode),
    /// Flag bits the action does not know.
    #[error("{kind}: flag bits {bits:#x} mean nothing to this action")]
    UnknownFlags {
        /// The action's name.
        kind: &'static str,
        /// The unknown bits.
        bits: u32,
    },
    /// The two curved-gripper emulations at once.
    #[error("push: the oscillate and yaw-feedback flags exclude each other")]
    ConflictingYaw,
    /// A parameter the action reads is NaN or infinite.
    #[error("{kind}: `{field}` is {value}, not a finite number")]
    NonFinite {
        /// The action's name.
        kind: &'static str,
        /// The wire field of [`ActionParams`].
        field: &'static str,
        /// The value received.
        value: f64,
    },
}

impl ActionOrder {
    /// The order to hold still.
    pub fn idle(seq: u64) -> Self {
        Self {
            seq,
            action: ActionSpec::Idle,
            wrench_filter_hz: 0.0,
        }
    }

    /// The wire form. Fields the action does not read stay zero.
    pub fn command(&self) -> ActionCommand {
        let (flags, mut params) = match self.action {
            ActionSpec::Idle => (0, ActionParams::default()),
            ActionSpec::Reach(p) => (0, p.to_wire()),
            ActionSpec::Translate(p) => (0, p.to_wire()),
            ActionSpec::Push(p) => (p.flags(), p.to_wire()),
            ActionSpec::Disconnect(p) => (0, p.to_wire()),
            ActionSpec::Raise(p) => (0, p.to_wire()),
            ActionSpec::Reorient(p) => (0, p.to_wire()),
        };
        params.wrench_filter_hz = self.wrench_filter_hz;
        ActionCommand {
            seq: self.seq,
            kind: self.action.kind() as u32,
            flags,
            params,
        }
    }
}

impl TryFrom<ActionCommand> for ActionOrder {
    type Error = InvalidAction;

    /// The typed form of a received command. Parameters the action does not read are
    /// ignored; those it reads must be finite.
    fn try_from(command: ActionCommand) -> Result<Self, InvalidAction> {
        let kind = ActionKind::try_from(command.kind)?;
        let read = Reader {
            kind,
            params: &command.params,
        };
        if kind != ActionKind::Push && command.flags != 0 {
            return Err(InvalidAction::UnknownFlags {
                kind: kind.name(),
                bits: command.flags,
            });
        }
        let action = match kind {
            ActionKind::Idle => ActionSpec::Idle,
            ActionKind::Reach => ActionSpec::Reach(ReachParams::from_wire(&read)?),
            ActionKind::Translate => ActionSpec::Translate(TranslateParams::from_wire(&read)?),
            ActionKind::Push => ActionSpec::Push(PushParams::from_wire(&read, command.flags)?),
            ActionKind::Disconnect => ActionSpec::Disconnect(DisconnectParams::from_wire(&read)?),
            ActionKind::Raise => ActionSpec::Raise(RaiseParams::from_wire(&read)?),
            ActionKind::Reorient => ActionSpec::Reorient(ReorientParams::from_wire(&read)?),
        };
        Ok(Self {
            seq: command.seq,
            action,
            wrench_filter_hz: read.get("wrench_filter_hz", |p| p.wrench_filter_hz)?,
        })
    }
}

/// Reads wire fields, refusing non-finite values by the field's name.
struct Reader<'a> {
    kind: ActionKind,
    params: &'a ActionParams,
}

impl Reader<'_> {
    fn get(
        &self,
        field: &'static str,
        value: fn(&ActionParams) -> f64,
    ) -> Result<f64, InvalidAction> {
        let value = value(self.params);
        if value.is_finite() {
            Ok(value)
        } else {
            Err(InvalidAction::NonFinite {
                kind: self.kind.name(),
                field,
                value,
            })
        }
    }
}

/// The mapping of a kind whose parameters are all numbers, written once as `field => slot`
/// pairs: `to_wire` writes each field to its slot and `from_wire` reads it back from the same
/// one (finite, or the slot's name in the error), so the two directions cannot disagree.
macro_rules! numeric_wire_mapping {
    ($params:ident { $($field:ident => $slot:ident),+ $(,)? }) => {
        impl $params {
            fn to_wire(self) -> ActionParams {
                ActionParams {
                    $($slot: self.$field,)+
                    ..Default::default()
                }
            }

            fn from_wire(r: &Reader) -> Result<Self, InvalidAction> {
                Ok(Self {
                    $($field: r.get(stringify!($slot), |p| p.$slot)?,)+
                })
            }
        }
    };
}

numeric_wire_mapping!(ReachParams {
    speed => speed,
    contact_force => end_force,
    calibrate => calibration_time,
    timeout => timeout,
});

numeric_wire_mapping!(TranslateParams {
    speed => speed,
    contact_force => end_force,
    support_force => support_force,
    support_damping => support_damping,
    calibrate => calibration_time,
    timeout => timeout,
});

numeric_wire_mapping!(DisconnectParams {
    speed => speed,
    height => distance,
    release_force => end_force,
    timeout => timeout,
});

numeric_wire_mapping!(RaiseParams {
    speed => speed,
    height => distance,
    timeout => timeout,
});

numeric_wire_mapping!(ReorientParams {
    rate => speed,
    angle => distance,
    timeout => timeout,
});

// The push carries flags and modes besides its numbers: its mapping is written out, `to_wire`
// and `from_wire` side by side.

/// Every flag a push knows.
const PUSH_FLAGS: u32 =
    action_flags::ALIGN | action_flags::OSCILLATE | action_flags::YAW_FEEDBACK | action_flags::DRAG;

impl PushParams {
    fn flags(&self) -> u32 {
        let align = if self.align { action_flags::ALIGN } else { 0 };
        let mode = match self.mode {
            PushMode::Push => 0,
            PushMode::Drag => action_flags::DRAG,
        };
        let yaw = match self.yaw {
            YawMode::None => 0,
            YawMode::Oscillate => action_flags::OSCILLATE,
            YawMode::Torque => action_flags::YAW_FEEDBACK,
        };
        align | mode | yaw
    }

    fn to_wire(self) -> ActionParams {
        ActionParams {
            speed: self.max_speed,
            distance: self.distance,
            push_force: self.push_force,
            push_damping: self.push_damping,
            support_force: self.support_force,
            support_damping: self.support_damping,
            align_gain: self.align_gain,
            align_rate: self.align_rate,
            align_speed_limit: self.align_speed_limit,
            regulation_lever: self.regulation_lever,
            align_deadband: self.align_deadband,
            lost_force: self.lost_force,
            lost_time: self.lost_time,
            yaw_amplitude: self.yaw_amplitude,
            yaw_frequency: self.yaw_frequency,
            yaw_gain: self.yaw_gain,
            timeout: self.timeout,
            ..Default::default()
        }
    }

    fn from_wire(r: &Reader, flags: u32) -> Result<Self, InvalidAction> {
        let unknown = flags & !PUSH_FLAGS;
        if unknown != 0 {
            return Err(InvalidAction::UnknownFlags {
                kind: ActionKind::Push.name(),
                bits: unknown,
            });
        }
        let has = |bit: u32| flags & bit != 0;
        let yaw = match (
            has(action_flags::OSCILLATE),
            has(action_flags::YAW_FEEDBACK),
        ) {
            (false, false) => YawMode::None,
            (true, false) => YawMode::Oscillate,
            (false, true) => YawMode::Torque,
            (true, true) => return Err(InvalidAction::ConflictingYaw),
        };
        Ok(Self {
            distance: r.get("distance", |p| p.distance)?,
            push_force: r.get("push_force", |p| p.push_force)?,
            push_damping: r.get("push_damping", |p| p.push_damping)?,
            max_speed: r.get("speed", |p| p.speed)?,
            align: has(action_flags::ALIGN),
            align_gain: r.get("align_gain", |p| p.align_gain)?,
            align_rate: r.get("align_rate", |p| p.align_rate)?,
            align_deadband: r.get("align_deadband", |p| p.align_deadband)?,
            regulation_lever: r.get("regulation_lever", |p| p.regulation_lever)?,
            align_speed_limit: r.get("align_speed_limit", |p| p.align_speed_limit)?,
            support_force: r.get("support_force", |p| p.support_force)?,
            support_damping: r.get("support_damping", |p| p.support_damping)?,
            lost_force: r.get("lost_force", |p| p.lost_force)?,
            lost_time: r.get("lost_time", |p| p.lost_time)?,
            mode: if has(action_flags::DRAG) {
                PushMode::Drag
            } else {
                PushMode::Push
            },
            yaw,
            yaw_amplitude: r.get("yaw_amplitude", |p| p.yaw_amplitude)?,
            yaw_frequency: r.get("yaw_frequency", |p| p.yaw_frequency)?,
            yaw_gain: r.get("yaw_gain", |p| p.yaw_gain)?,
            timeout: r.get("timeout", |p| p.timeout)?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn finite() -> impl Strategy<Value = f64> {
        prop::num::f64::NORMAL | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO
    }

    fn push_params(v: [f64; 17], align: bool, mode: PushMode, yaw: YawMode) -> PushParams {
        let [distance, push_force, push_damping, max_speed, align_gain, align_rate, align_deadband, regulation_lever, align_speed_limit, support_force, support_damping, lost_force, lost_time, yaw_amplitude, yaw_frequency, yaw_gain, timeout] =
            v;
        PushParams {
            distance,
            push_force,
            push_damping,
            max_speed,
            align,
            align_gain,
            align_rate,
            align_deadband,
            regulation_lever,
            align_speed_limit,
            support_force,
            support_damping,
            lost_force,
            lost_time,
            mode,
            yaw,
            yaw_amplitude,
            yaw_frequency,
            yaw_gain,
            timeout,
        }
    }

    fn push() -> impl Strategy<Value = PushParams> {
        let mode = prop_oneof![Just(PushMode::Push), Just(PushMode::Drag)];
        let yaw = prop_oneof![
            Just(YawMode::None),
            Just(YawMode::Oscillate),
            Just(YawMode::Torque)
        ];
        (prop::array::uniform17(finite()), any::<bool>(), mode, yaw)
            .prop_map(|(v, align, mode, yaw)| push_params(v, align, mode, yaw))
    }

    fn spec() -> impl Strategy<Value = ActionSpec> {
        prop_oneof![
            Just(ActionSpec::Idle),
            prop::array::uniform4(finite()).prop_map(
                |[speed, contact_force, calibrate, timeout]| {
                    ActionSpec::Reach(ReachParams {
                        speed,
                        contact_force,
                        calibrate,
                        timeout,
                    })
                }
            ),
            prop::array::uniform6(finite()).prop_map(
                |[speed, contact_force, support_force, support_damping, calibrate, timeout]| {
                    ActionSpec::Translate(TranslateParams {
                        speed,
                        contact_force,
                        support_force,
                        support_damping,
                        calibrate,
                        timeout,
                    })
                }
            ),
            push().prop_map(ActionSpec::Push),
            prop::array::uniform4(finite()).prop_map(|[speed, height, release_force, timeout]| {
                ActionSpec::Disconnect(DisconnectParams {
                    speed,
                    height,
                    release_force,
                    timeout,
                })
            }),
            prop::array::uniform3(finite()).prop_map(|[speed, height, timeout]| {
                ActionSpec::Raise(RaiseParams {
                    speed,
                    height,
                    timeout,
                })
            }),
            prop::array::uniform3(finite()).prop_map(|[rate, angle, timeout]| {
                ActionSpec::Reorient(ReorientParams {
                    rate,
                    angle,
                    timeout,
                })
            }),
        ]
    }

    fn order() -> impl Strategy<Value = ActionOrder> {
        (any::<u64>(), spec(), finite()).prop_map(|(seq, action, wrench_filter_hz)| ActionOrder {
            seq,
            action,
            wrench_filter_hz,
        })
    }

    proptest! {
        // Random values in every field: a field the wire form drops, or two fields sharing
        // one wire slot, come back changed.
        #[test]
        fn typed_orders_survive_the_wire(order in order()) {
            let command = order.command();
            prop_assert_eq!(command.kind, order.action.kind() as u32);
            prop_assert_eq!(ActionOrder::try_from(command), Ok(order));
        }

        // What the typed side writes is all the wire carries: read back and written again,
        // a command is the same record, unread fields zero included.
        #[test]
        fn commands_written_from_orders_survive_the_typed_view(order in order()) {
            let command = order.command();
            let again = ActionOrder::try_from(command).map(|o| o.command());
            prop_assert_eq!(again, Ok(command));
        }
    }

    // The round trip cannot see a mapping that is wrong the same way in both directions; the
    // wire slots are also read by name elsewhere (recordings), so they are pinned here.
    #[test]
    fn each_parameter_lands_in_its_documented_wire_field() {
        let values: [f64; 17] = std::array::from_fn(|i| i as f64 + 1.0);
        let p = push_params(values, true, PushMode::Drag, YawMode::Torque);
        let c = ActionOrder {
            seq: 4,
            action: ActionSpec::Push(p),
            wrench_filter_hz: 25.0,
        }
        .command();
        assert_eq!(c.seq, 4);
        assert_eq!(c.kind, ActionKind::Push as u32);
        assert_eq!(
            c.flags,
            action_flags::ALIGN | action_flags::DRAG | action_flags::YAW_FEEDBACK
        );
        let w = c.params;
        let wire = [
            w.distance,
            w.push_force,
            w.push_damping,
            w.speed,
            w.align_gain,
            w.align_rate,
            w.align_deadband,
            w.regulation_lever,
            w.align_speed_limit,
            w.support_force,
            w.support_damping,
            w.lost_force,
            w.lost_time,
            w.yaw_amplitude,
            w.yaw_frequency,
            w.yaw_gain,
            w.timeout,
        ];
        assert_eq!(wire, values);
        assert_eq!((w.end_force, w.calibration_time), (0.0, 0.0));
        assert_eq!(w.wrench_filter_hz, 25.0);

        let turn = ReorientDegrees {
            angular_speed: 0.3,
            angle_deg: -90.0,
            timeout: 7.0,
        };
        let w = ActionOrder {
            seq: 1,
            action: ActionSpec::Reorient(turn.params()),
            wrench_filter_hz: 0.0,
        }
        .command()
        .params;
        assert_eq!((w.speed, w.timeout), (0.3, 7.0));
        assert_eq!(w.distance, -std::f64::consts::FRAC_PI_2);

        let lift = DisconnectParams {
            speed: 0.01,
            height: 0.05,
            release_force: 0.5,
            timeout: 3.0,
        };
        let w = ActionOrder {
            seq: 1,
            action: ActionSpec::Disconnect(lift),
            wrench_filter_hz: 0.0,
        }
        .command()
        .params;
        assert_eq!(
            (w.speed, w.distance, w.end_force, w.timeout),
            (0.01, 0.05, 0.5, 3.0)
        );
        let reach = ReachParams {
            speed: 0.02,
            contact_force: 2.0,
            calibrate: 0.2,
            timeout: 9.0,
        };
        let w = ActionOrder {
            seq: 1,
            action: ActionSpec::Reach(reach),
            wrench_filter_hz: 0.0,
        }
        .command()
        .params;
        assert_eq!(
            (w.speed, w.end_force, w.calibration_time, w.timeout),
            (0.02, 2.0, 0.2, 9.0)
        );
    }

    #[test]
    fn the_hold_order_is_an_idle_command_with_nothing_else_set() {
        assert_eq!(
            ActionOrder::idle(5).command(),
            ActionCommand {
                seq: 5,
                kind: ActionKind::Idle as u32,
                ..Default::default()
            }
        );
    }

    fn command(kind: ActionKind, flags: u32) -> ActionCommand {
        ActionCommand {
            seq: 1,
            kind: kind as u32,
            flags,
            params: ActionParams {
                timeout: 5.0,
                ..Default::default()
            },
        }
    }

    fn error(command: ActionCommand) -> String {
        ActionOrder::try_from(command).unwrap_err().to_string()
    }

    #[test]
    fn invalid_wire_values_are_refused_with_a_reason() {
        let unknown = ActionCommand {
            kind: 77,
            ..Default::default()
        };
        assert_eq!(error(unknown), "unknown action code 77");
        assert_eq!(
            error(command(ActionKind::Reach, action_flags::ALIGN)),
            "reach: flag bits 0x1 mean nothing to this action"
        );
        assert_eq!(
            error(command(ActionKind::Push, action_flags::ALIGN | 1 << 9)),
            "push: flag bits 0x200 mean nothing to this action"
        );
        assert_eq!(
            error(command(
                ActionKind::Push,
                action_flags::OSCILLATE | action_flags::YAW_FEEDBACK
            )),
            "push: the oscillate and yaw-feedback flags exclude each other"
        );
        let mut nan = command(ActionKind::Raise, 0);
        nan.params.distance = f64::NAN;
        assert_eq!(error(nan), "raise: `distance` is NaN, not a finite number");
        let mut filter = command(ActionKind::Idle, 0);
        filter.params.wrench_filter_hz = f64::INFINITY;
        assert_eq!(
            error(filter),
            "idle: `wrench_filter_hz` is inf, not a finite number"
        );
    }

    #[test]
    fn fields_an_action_does_not_read_are_ignored() {
        let mut c = command(ActionKind::Reach, 0);
        c.params.distance = f64::NAN;
        c.params.push_force = 3.0;
        let order = ActionOrder::try_from(c).unwrap();
        assert_eq!(
            order.action,
            ActionSpec::Reach(ReachParams {
                speed: 0.0,
                contact_force: 0.0,
                calibrate: 0.0,
                timeout: 5.0,
            })
        );
        assert_eq!(order.action.timeout(), Some(5.0));
        assert_eq!(ActionSpec::Idle.timeout(), None);
    }
}
