//! The JSON form of each message as stored in the recording, and the way back.
//!
//! The layout follows Foxglove's conventions so that its panels name every field: vectors are
//! `{x, y, z}` objects, orientations `{x, y, z, w}`, poses `{position, orientation}`. Codes
//! travel as the number plus a readable name (`wrench_frame_name`, `kind_name`, ...), and
//! status bits as booleans beside the raw word, so that a plot panel can graph them. Reading
//! back uses only the raw fields; the readable ones are for people.

use std::collections::BTreeMap;

use serde::de::{self, Visitor};
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use shared_types::{
    action_flags, command_flags, status, ActionCommand, ActionKind, ActionOutcome, ActionParams,
    ActionStatus, EndReason, Frame, LinkDiagnostics, ObjectPoses, Pose, RobotState, Twist,
    TwistCommand, Wrench, MAX_OBJECTS,
};

/// An `f64` that survives JSON. JSON has no NaN or infinity and `serde_json` would write
/// `null`, losing which one it was; a rejected command's cause matters, so they are written
/// as the strings JavaScript prints for them (`"NaN"`, `"Infinity"`, `"-Infinity"`).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Num(pub f64);

impl Serialize for Num {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let value = self.0;
        if value.is_finite() {
            serializer.serialize_f64(value)
        } else if value.is_nan() {
            serializer.serialize_str("NaN")
        } else if value > 0.0 {
            serializer.serialize_str("Infinity")
        } else {
            serializer.serialize_str("-Infinity")
        }
    }
}

impl<'de> Deserialize<'de> for Num {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct NumVisitor;
        impl Visitor<'_> for NumVisitor {
            type Value = Num;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a number, \"NaN\", \"Infinity\" or \"-Infinity\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Num, E> {
                Ok(Num(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Num, E> {
                Ok(Num(v as f64))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Num, E> {
                Ok(Num(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<Num, E> {
                match v {
                    "NaN" => Ok(Num(f64::NAN)),
                    "Infinity" => Ok(Num(f64::INFINITY)),
                    "-Infinity" => Ok(Num(f64::NEG_INFINITY)),
                    _ => Err(E::invalid_value(de::Unexpected::Str(v), &self)),
                }
            }
            // What other JSON writers make of a non-finite number.
            fn visit_unit<E: de::Error>(self) -> Result<Num, E> {
                Ok(Num(f64::NAN))
            }
        }
        deserializer.deserialize_any(NumVisitor)
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Vector3 {
    x: Num,
    y: Num,
    z: Num,
}

impl From<[f64; 3]> for Vector3 {
    fn from([x, y, z]: [f64; 3]) -> Self {
        Self {
            x: Num(x),
            y: Num(y),
            z: Num(z),
        }
    }
}

impl From<Vector3> for [f64; 3] {
    fn from(v: Vector3) -> Self {
        [v.x.0, v.y.0, v.z.0]
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Quaternion {
    x: Num,
    y: Num,
    z: Num,
    w: Num,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct PoseJson {
    position: Vector3,
    orientation: Quaternion,
}

impl From<&Pose> for PoseJson {
    fn from(p: &Pose) -> Self {
        let [x, y, z, w] = p.orientation;
        Self {
            position: p.position.into(),
            orientation: Quaternion {
                x: Num(x),
                y: Num(y),
                z: Num(z),
                w: Num(w),
            },
        }
    }
}

impl From<PoseJson> for Pose {
    fn from(p: PoseJson) -> Self {
        let q = p.orientation;
        Pose {
            position: p.position.into(),
            orientation: [q.x.0, q.y.0, q.z.0, q.w.0],
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct TwistJson {
    linear: Vector3,
    angular: Vector3,
}

impl From<&Twist> for TwistJson {
    fn from(t: &Twist) -> Self {
        Self {
            linear: t.linear.into(),
            angular: t.angular.into(),
        }
    }
}

impl From<TwistJson> for Twist {
    fn from(t: TwistJson) -> Self {
        Twist {
            linear: t.linear.into(),
            angular: t.angular.into(),
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct WrenchJson {
    force: Vector3,
    torque: Vector3,
}

impl From<&Wrench> for WrenchJson {
    fn from(w: &Wrench) -> Self {
        Self {
            force: w.force.into(),
            torque: w.torque.into(),
        }
    }
}

impl From<WrenchJson> for Wrench {
    fn from(w: WrenchJson) -> Self {
        Wrench {
            force: w.force.into(),
            torque: w.torque.into(),
        }
    }
}

fn frame_name(code: u32) -> &'static str {
    match Frame::try_from(code) {
        Ok(Frame::World) => "world",
        Ok(Frame::Tool) => "tool",
        Err(_) => "unknown",
    }
}

/// [`RobotState::status`] bit by bit.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(crate) struct StatusFlags {
    holding: bool,
    command_stale: bool,
    command_rejected: bool,
    command_clamped: bool,
    simulated: bool,
    shutting_down: bool,
}

impl From<u32> for StatusFlags {
    fn from(bits: u32) -> Self {
        Self {
            holding: bits & status::HOLDING != 0,
            command_stale: bits & status::COMMAND_STALE != 0,
            command_rejected: bits & status::COMMAND_REJECTED != 0,
            command_clamped: bits & status::COMMAND_CLAMPED != 0,
            simulated: bits & status::SIMULATED != 0,
            shutting_down: bits & status::SHUTTING_DOWN != 0,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct RobotStateJson {
    seq: u64,
    stamp_ns: u64,
    tcp_pose: PoseJson,
    tcp_twist: TwistJson,
    wrench: WrenchJson,
    wrench_frame: u32,
    #[serde(default)]
    wrench_frame_name: String,
    status: u32,
    #[serde(default)]
    status_flags: StatusFlags,
    /// -1 when no command was applied yet: `u64::MAX` does not survive a JavaScript reader.
    applied_command_seq: i64,
    commands_missed: u64,
    commands_clamped: u64,
    commands_rejected: u64,
}

/// `u64::MAX` (none) as -1; real sequence numbers never reach `i64::MAX`.
fn optional_seq(seq: u64) -> i64 {
    i64::try_from(seq).unwrap_or(-1)
}

impl From<&RobotState> for RobotStateJson {
    fn from(s: &RobotState) -> Self {
        Self {
            seq: s.seq,
            stamp_ns: s.stamp_ns,
            tcp_pose: (&s.tcp_pose).into(),
            tcp_twist: (&s.tcp_twist).into(),
            wrench: (&s.wrench).into(),
            wrench_frame: s.wrench_frame,
            wrench_frame_name: frame_name(s.wrench_frame).to_string(),
            status: s.status,
            status_flags: s.status.into(),
            applied_command_seq: optional_seq(s.applied_command_seq),
            commands_missed: s.commands_missed,
            commands_clamped: s.commands_clamped,
            commands_rejected: s.commands_rejected,
        }
    }
}

impl From<RobotStateJson> for RobotState {
    fn from(s: RobotStateJson) -> Self {
        RobotState {
            seq: s.seq,
            stamp_ns: s.stamp_ns,
            tcp_pose: s.tcp_pose.into(),
            tcp_twist: s.tcp_twist.into(),
            wrench: s.wrench.into(),
            wrench_frame: s.wrench_frame,
            status: s.status,
            applied_command_seq: u64::try_from(s.applied_command_seq).unwrap_or(u64::MAX),
            commands_missed: s.commands_missed,
            commands_clamped: s.commands_clamped,
            commands_rejected: s.commands_rejected,
            // Wall-clock stamps of the latency bench; recordings do not carry them.
            sent_ns: 0,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct TwistCommandJson {
    seq: u64,
    answers_state: u64,
    action_seq: u64,
    twist: TwistJson,
    frame: u32,
    #[serde(default)]
    frame_name: String,
    flags: u32,
    #[serde(default)]
    hold: bool,
}

impl From<&TwistCommand> for TwistCommandJson {
    fn from(c: &TwistCommand) -> Self {
        Self {
            seq: c.seq,
            answers_state: c.answers_state,
            action_seq: c.action_seq,
            twist: (&c.twist).into(),
            frame: c.frame,
            frame_name: frame_name(c.frame).to_string(),
            flags: c.flags,
            hold: c.flags & command_flags::HOLD != 0,
        }
    }
}

impl From<TwistCommandJson> for TwistCommand {
    fn from(c: TwistCommandJson) -> Self {
        TwistCommand {
            seq: c.seq,
            answers_state: c.answers_state,
            action_seq: c.action_seq,
            twist: c.twist.into(),
            frame: c.frame,
            flags: c.flags,
            // Wall-clock stamps of the latency bench; recordings do not carry them.
            state_received_ns: 0,
            sent_ns: 0,
        }
    }
}

/// One field of [`ActionParams`]: its name, description with unit, and accessors.
pub(crate) struct ParamField {
    pub name: &'static str,
    pub description: &'static str,
    pub get: fn(&ActionParams) -> f64,
    pub set: fn(&mut ActionParams, f64),
}

macro_rules! param_fields {
    ($($field:ident: $description:literal),* $(,)?) => {
        /// Every field of [`ActionParams`], listed once for the JSON form, its schema and the
        /// CSV export.
        pub(crate) const PARAMS: &[ParamField] = &[$(ParamField {
            name: stringify!($field),
            description: $description,
            get: |p| p.$field,
            set: |p, v| p.$field = v,
        }),*];
    };
}

param_fields! {
    speed: "Nominal speed of the main motion, m/s",
    end_force: "Force that ends the action, N",
    distance: "Distance that ends the action, m",
    push_force: "Admittance force reference along the push axis, N",
    push_damping: "Admittance damping along the push axis, N·s/m",
    support_force: "Support force kept along z, N",
    support_damping: "Admittance damping along z, N·s/m",
    align_gain: "Alignment gain k in v = -k tau_z, (m/s)/(N·m)",
    align_speed_limit: "Limit on the alignment speed, m/s",
    lost_force: "Force below which contact counts as lost, N",
    lost_time: "How long contact may stay lost, s",
    regulation_lever: "Lever arm at which the push stops, m",
    align_deadband: "Alignment deadband as a lever arm, m",
    yaw_amplitude: "Curved-gripper emulation: amplitude (open loop) or limit (closed loop) of omega_z, rad/s",
    yaw_frequency: "Curved-gripper emulation, open loop: frequency, Hz",
    yaw_gain: "Curved-gripper emulation, closed loop: gain k_z, (rad/s)/(N·m)",
    calibration_time: "Sensor calibration at the start of the action, s (0: none)",
    timeout: "Plant time after which the action fails, s",
    wrench_filter_hz: "Cut-off of the controller's wrench low-pass, Hz (0: unfiltered)",
}

/// [`ActionParams`] by field name. A field missing from an older recording reads as 0.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(transparent)]
pub(crate) struct ActionParamsJson(BTreeMap<String, Num>);

impl From<&ActionParams> for ActionParamsJson {
    fn from(p: &ActionParams) -> Self {
        Self(
            PARAMS
                .iter()
                .map(|f| (f.name.to_string(), Num((f.get)(p))))
                .collect(),
        )
    }
}

impl From<ActionParamsJson> for ActionParams {
    fn from(p: ActionParamsJson) -> Self {
        let mut params = ActionParams::default();
        for field in PARAMS {
            if let Some(value) = p.0.get(field.name) {
                (field.set)(&mut params, value.0);
            }
        }
        params
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct ActionCommandJson {
    seq: u64,
    kind: u32,
    #[serde(default)]
    kind_name: String,
    flags: u32,
    #[serde(default)]
    align: bool,
    params: ActionParamsJson,
}

impl From<&ActionCommand> for ActionCommandJson {
    fn from(a: &ActionCommand) -> Self {
        Self {
            seq: a.seq,
            kind: a.kind,
            kind_name: ActionKind::try_from(a.kind)
                .map_or("unknown", ActionKind::name)
                .to_string(),
            flags: a.flags,
            align: a.flags & action_flags::ALIGN != 0,
            params: (&a.params).into(),
        }
    }
}

impl From<ActionCommandJson> for ActionCommand {
    fn from(a: ActionCommandJson) -> Self {
        ActionCommand {
            seq: a.seq,
            kind: a.kind,
            flags: a.flags,
            params: a.params.into(),
        }
    }
}

fn outcome_name(code: u32) -> &'static str {
    match ActionOutcome::try_from(code) {
        Ok(ActionOutcome::Started) => "started",
        Ok(ActionOutcome::Done) => "done",
        Ok(ActionOutcome::Failed) => "failed",
        Err(_) => "unknown",
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct ActionStatusJson {
    action_seq: u64,
    state_seq: u64,
    outcome: u32,
    #[serde(default)]
    outcome_name: String,
    reason: u32,
    #[serde(default)]
    reason_name: String,
    max_force: Num,
    max_torque_z: Num,
    travelled: Num,
    #[serde(default)]
    detail: String,
}

impl From<&ActionStatus> for ActionStatusJson {
    fn from(s: &ActionStatus) -> Self {
        Self {
            action_seq: s.action_seq,
            state_seq: s.state_seq,
            outcome: s.outcome,
            outcome_name: outcome_name(s.outcome).to_string(),
            reason: s.reason,
            reason_name: EndReason::try_from(s.reason)
                .map_or("unknown", EndReason::describe)
                .to_string(),
            max_force: Num(s.max_force),
            max_torque_z: Num(s.max_torque_z),
            travelled: Num(s.travelled),
            detail: s.detail().to_string(),
        }
    }
}

impl From<ActionStatusJson> for ActionStatus {
    fn from(s: ActionStatusJson) -> Self {
        let mut status = ActionStatus {
            action_seq: s.action_seq,
            state_seq: s.state_seq,
            outcome: s.outcome,
            reason: s.reason,
            max_force: s.max_force.0,
            max_torque_z: s.max_torque_z.0,
            travelled: s.travelled.0,
            ..Default::default()
        };
        status.set_detail(&s.detail);
        status
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct ObjectPosesJson {
    seq: u64,
    stamp_ns: u64,
    count: u32,
    /// Only the `count` valid entries (at most [`MAX_OBJECTS`]).
    poses: Vec<PoseJson>,
}

impl From<&ObjectPoses> for ObjectPosesJson {
    fn from(o: &ObjectPoses) -> Self {
        let valid = (o.count as usize).min(MAX_OBJECTS);
        Self {
            seq: o.seq,
            stamp_ns: o.stamp_ns,
            count: o.count,
            poses: o.poses[..valid].iter().map(PoseJson::from).collect(),
        }
    }
}

impl From<ObjectPosesJson> for ObjectPoses {
    fn from(o: ObjectPosesJson) -> Self {
        let mut poses = [Pose::default(); MAX_OBJECTS];
        // A count beyond the entries present would make readers index garbage.
        let valid = (o.count as usize).min(o.poses.len()).min(MAX_OBJECTS);
        for (slot, pose) in poses.iter_mut().zip(o.poses) {
            *slot = pose.into();
        }
        ObjectPoses {
            seq: o.seq,
            stamp_ns: o.stamp_ns,
            count: valid as u32,
            reserved: 0,
            poses,
        }
    }
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct LinkDiagnosticsJson {
    seq: u64,
    stamp_ns: u64,
    state: u32,
    quality: u32,
    answer_rate: Num,
    latency: Num,
    jitter: Num,
    misses: u64,
    malformed: u64,
    commands_missed: u64,
    last_fallback: u32,
}

impl From<&LinkDiagnostics> for LinkDiagnosticsJson {
    fn from(l: &LinkDiagnostics) -> Self {
        Self {
            seq: l.seq,
            stamp_ns: l.stamp_ns,
            state: l.state,
            quality: l.quality,
            answer_rate: Num(l.answer_rate),
            latency: Num(l.latency),
            jitter: Num(l.jitter),
            misses: l.misses,
            malformed: l.malformed,
            commands_missed: l.commands_missed,
            last_fallback: l.last_fallback,
        }
    }
}

impl From<LinkDiagnosticsJson> for LinkDiagnostics {
    fn from(l: LinkDiagnosticsJson) -> Self {
        LinkDiagnostics {
            seq: l.seq,
            stamp_ns: l.stamp_ns,
            state: l.state,
            quality: l.quality,
            answer_rate: l.answer_rate.0,
            latency: l.latency.0,
            jitter: l.jitter.0,
            misses: l.misses,
            malformed: l.malformed,
            commands_missed: l.commands_missed,
            last_fallback: l.last_fallback,
            reserved: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn round_trip<J, T>(message: &T) -> T
    where
        for<'a> J: From<&'a T> + Serialize + serde::de::DeserializeOwned,
        T: From<J>,
    {
        let text = serde_json::to_string(&J::from(message)).unwrap();
        T::from(serde_json::from_str::<J>(&text).unwrap())
    }

    #[test]
    fn every_message_survives_the_round_trip() {
        let state = RobotState {
            seq: 12,
            stamp_ns: 12_000_000,
            tcp_pose: Pose {
                position: [0.1, -0.2, 0.3],
                orientation: [0.0, 0.0, 0.38268343236508984, 0.9238795325112867],
            },
            tcp_twist: Twist {
                linear: [1e-17, 2.5, -3.0],
                angular: [0.0, 0.0, 0.1],
            },
            wrench: Wrench {
                force: [1.0, -2.0, 3.25],
                torque: [0.0, 0.0, -0.004],
            },
            wrench_frame: 1,
            status: status::SIMULATED | status::HOLDING,
            applied_command_seq: u64::MAX,
            commands_missed: 3,
            commands_clamped: 1,
            commands_rejected: 2,
            ..Default::default()
        };
        assert_eq!(round_trip::<RobotStateJson, _>(&state), state);
        let applied = RobotState {
            applied_command_seq: 11,
            ..state
        };
        assert_eq!(round_trip::<RobotStateJson, _>(&applied), applied);

        let command = TwistCommand {
            seq: 5,
            answers_state: 4,
            action_seq: 2,
            twist: Twist {
                linear: [0.01, 0.02, -0.03],
                angular: [0.0, 0.0, 0.5],
            },
            frame: 1,
            flags: command_flags::HOLD,
            ..Default::default()
        };
        assert_eq!(round_trip::<TwistCommandJson, _>(&command), command);

        let action = ActionCommand {
            seq: 3,
            kind: ActionKind::Push as u32,
            flags: action_flags::ALIGN,
            params: ActionParams {
                speed: 0.02,
                distance: 0.3,
                timeout: 30.0,
                ..Default::default()
            },
        };
        assert_eq!(round_trip::<ActionCommandJson, _>(&action), action);

        let mut report = ActionStatus {
            action_seq: 3,
            state_seq: 1500,
            outcome: ActionOutcome::Failed as u32,
            reason: EndReason::BadInput as u32,
            max_force: 7.5,
            max_torque_z: 0.02,
            travelled: 0.301,
            ..Default::default()
        };
        report.set_detail("wrench.torque");
        assert_eq!(round_trip::<ActionStatusJson, _>(&report), report);

        let mut objects = ObjectPoses {
            seq: 9,
            stamp_ns: 9_000_000,
            count: 2,
            ..Default::default()
        };
        objects.poses[1].position = [0.0, 0.3, 0.025];
        assert_eq!(round_trip::<ObjectPosesJson, _>(&objects), objects);

        let link = LinkDiagnostics {
            seq: 1,
            stamp_ns: 1_000_000,
            state: 2,
            quality: 3,
            answer_rate: 0.99,
            latency: 0.0004,
            jitter: 0.00001,
            misses: 4,
            malformed: 1,
            commands_missed: 2,
            last_fallback: 7,
            reserved: 0,
        };
        assert_eq!(round_trip::<LinkDiagnosticsJson, _>(&link), link);
    }

    #[test]
    fn every_action_parameter_is_listed() {
        // ActionParams is all f64: a field added there and not to PARAMS would go unrecorded.
        assert_eq!(
            PARAMS.len(),
            std::mem::size_of::<ActionParams>() / std::mem::size_of::<f64>()
        );
        let mut params = ActionParams::default();
        for (i, field) in PARAMS.iter().enumerate() {
            (field.set)(&mut params, i as f64 + 1.0);
        }
        for (i, field) in PARAMS.iter().enumerate() {
            assert_eq!((field.get)(&params), i as f64 + 1.0, "{}", field.name);
        }
    }

    #[test]
    fn non_finite_values_keep_their_kind() {
        let command = TwistCommand {
            twist: Twist {
                linear: [f64::NAN, f64::INFINITY, f64::NEG_INFINITY],
                angular: [0.0; 3],
            },
            ..Default::default()
        };
        let text = serde_json::to_string(&TwistCommandJson::from(&command)).unwrap();
        assert!(
            text.contains(r#""x":"NaN","y":"Infinity","z":"-Infinity""#),
            "{text}"
        );
        let back = round_trip::<TwistCommandJson, _>(&command);
        assert!(back.twist.linear[0].is_nan());
        assert_eq!(back.twist.linear[1], f64::INFINITY);
        assert_eq!(back.twist.linear[2], f64::NEG_INFINITY);
        assert!(serde_json::from_str::<Num>("\"fast\"").is_err());
        assert!(serde_json::from_str::<Num>("null").unwrap().0.is_nan());
    }

    #[test]
    fn a_count_beyond_the_entries_present_is_cut() {
        let text = r#"{"seq":1,"stamp_ns":2,"count":9,"poses":[]}"#;
        let objects = ObjectPoses::from(serde_json::from_str::<ObjectPosesJson>(text).unwrap());
        assert_eq!(objects.count, 0);
    }
}
