//! The JSON form of each message as stored in the recording, and the way back, both walked
//! from the message's one description ([`shared_types::describe`]).
//!
//! The layout follows Foxglove's conventions so that its panels name every field: number
//! arrays with named components are objects (`{x, y, z}`, `{x, y, z, w}`), parts are nested
//! objects, poses `{position, orientation}`. Codes travel as the number plus a readable name
//! (`wrench_frame_name`, `kind_name`, ...), and status bits as booleans beside the raw word, so
//! that a plot panel can graph them. A sequence number that means none is -1 (`u64::MAX` does
//! not survive a JavaScript reader). A counted array carries its valid entries only; local
//! fields (bench stamps) and padding are left out. Reading back uses only the raw fields; the
//! readable ones are for people.
//!
//! Non-finite numbers: JSON has none, and the schema gives every number the single type
//! `number` (viewers refuse type unions), so a NaN or infinite value is left out of its object
//! and named in the message's [`NON_FINITE`] object instead, by its dotted path, with the
//! string JavaScript prints for it (`"NaN"`, `"Infinity"`, `"-Infinity"`): a rejected
//! command's cause matters. The schema says exactly that, so writer and schema agree. A field
//! missing without such an entry (a recording made before the field existed) reads as its
//! type's default. Recordings that wrote the strings, or `null`, in place of the number still
//! read.

use anyhow::{anyhow, bail, Context, Result};
use serde::ser::{SerializeMap, SerializeSeq};
use serde::{Serialize, Serializer};
use serde_json::{Map, Value as Json};
use shared_types::describe::{
    self, Described, Entries, Field, Fields, Items, Leaf, Role, Shape, Value, ValueMut,
};

/// The key of the object that names a message's non-finite numbers.
pub const NON_FINITE: &str = "non_finite";

/// The JSON form of `message`.
pub(crate) fn to_json(message: &dyn Fields) -> serde_json::Result<Vec<u8>> {
    serde_json::to_vec(&Message(message))
}

/// The message encoded in `bytes`.
pub(crate) fn from_json<T: Described>(bytes: &[u8]) -> Result<T> {
    let json: Json = serde_json::from_slice(bytes).context("not JSON")?;
    let object = json.as_object().context("not a JSON object")?;
    let non_finite = match object.get(NON_FINITE) {
        None => None,
        Some(Json::Object(names)) => Some(names),
        Some(other) => bail!("{NON_FINITE}: expected an object, got {other}"),
    };
    let mut message = T::default();
    Reader { non_finite }.fields(&mut message, object, "")?;
    Ok(message)
}

/// How JavaScript spells a non-finite number.
fn spelled(value: f64) -> &'static str {
    if value.is_nan() {
        "NaN"
    } else if value > 0.0 {
        "Infinity"
    } else {
        "-Infinity"
    }
}

fn unspelled(text: &str) -> Option<f64> {
    match text {
        "NaN" => Some(f64::NAN),
        "Infinity" => Some(f64::INFINITY),
        "-Infinity" => Some(f64::NEG_INFINITY),
        _ => None,
    }
}

/// A top-level message: its fields, then the names of its non-finite numbers if any.
struct Message<'a>(&'a dyn Fields);

impl Serialize for Message<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut non_finite = Vec::new();
        describe::leaves(self.0, Entries::Valid, &mut |path, _, leaf| {
            if let Leaf::F64(v) = leaf {
                if !v.is_finite() {
                    non_finite.push((path.dotted(), spelled(v)));
                }
            }
        });
        let mut map = serializer.serialize_map(None)?;
        write_fields(&mut map, self.0)?;
        if !non_finite.is_empty() {
            map.serialize_entry(NON_FINITE, &NonFinite(&non_finite))?;
        }
        map.end()
    }
}

struct NonFinite<'a>(&'a [(String, &'static str)]);

impl Serialize for NonFinite<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_map(self.0.iter().map(|(path, value)| (path, value)))
    }
}

/// A nested part.
struct Object<'a>(&'a dyn Fields);

impl Serialize for Object<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(None)?;
        write_fields(&mut map, self.0)?;
        map.end()
    }
}

/// The valid entries of an array of parts.
struct Array<'a>(&'a dyn Items, usize);

impl Serialize for Array<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let Array(items, valid) = *self;
        let mut seq = serializer.serialize_seq(Some(valid))?;
        for item in (0..valid).filter_map(|i| items.item(i)) {
            seq.serialize_element(&Object(item))?;
        }
        seq.end()
    }
}

/// Named components; the non-finite ones are left out.
struct Components<'a>(&'static [&'static str], &'a [f64]);

impl Serialize for Components<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(None)?;
        for (name, value) in self.0.iter().zip(self.1) {
            if value.is_finite() {
                map.serialize_entry(name, value)?;
            }
        }
        map.end()
    }
}

/// Named bits of a word as booleans.
struct Bits(&'static [describe::Flag], u32);

impl Serialize for Bits {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.collect_map(
            self.0
                .iter()
                .map(|flag| (flag.name, self.1 & flag.bit != 0)),
        )
    }
}

fn write_fields<M: SerializeMap>(map: &mut M, value: &dyn Fields) -> Result<(), M::Error> {
    let mut result = Ok(());
    value.visit(&mut |field, value| {
        if result.is_ok() && field.role.recorded() {
            result = write_field(map, field, value);
        }
    });
    result
}

fn write_field<M: SerializeMap>(
    map: &mut M,
    field: &Field,
    value: Value<'_>,
) -> Result<(), M::Error> {
    let name = field.name;
    match value {
        Value::U32(v) => map.serialize_entry(name, &v)?,
        Value::U64(u64::MAX) if matches!(field.role, Role::SeqOrNone) => {
            map.serialize_entry(name, &-1)?
        }
        Value::U64(v) => map.serialize_entry(name, &v)?,
        Value::F64(v) if v.is_finite() => map.serialize_entry(name, &v)?,
        Value::F64(_) => {}
        Value::Components(values) => {
            let names = match field.shape {
                Shape::Components(components) => components.names,
                _ => &[],
            };
            map.serialize_entry(name, &Components(names, values))?
        }
        Value::Text(bytes) => map.serialize_entry(name, describe::text(bytes))?,
        Value::Part(part) => map.serialize_entry(name, &Object(part))?,
        Value::Parts(items, valid) => map.serialize_entry(name, &Array(items, valid))?,
    }
    match (field.role, value) {
        (Role::Code(code), Value::U32(v)) => {
            map.serialize_entry(&format!("{name}_name"), code.name_of(v))
        }
        (Role::Flags(flags), Value::U32(word)) => match &flags.group {
            Some(group) => map.serialize_entry(group.name, &Bits(flags.bits, word)),
            None => flags
                .bits
                .iter()
                .try_for_each(|flag| map.serialize_entry(flag.name, &(word & flag.bit != 0))),
        },
        _ => Ok(()),
    }
}

/// Reads fields back from a JSON object, the non-finite names at hand.
struct Reader<'a> {
    non_finite: Option<&'a Map<String, Json>>,
}

fn join(prefix: &str, name: &str) -> String {
    if prefix.is_empty() {
        name.to_string()
    } else {
        format!("{prefix}.{name}")
    }
}

impl Reader<'_> {
    fn fields(
        &self,
        target: &mut dyn Fields,
        object: &Map<String, Json>,
        prefix: &str,
    ) -> Result<()> {
        let mut result = Ok(());
        target.visit_mut(&mut |field, value| {
            if result.is_ok() && field.role.recorded() {
                let path = join(prefix, field.name);
                result = self.field(field, value, object.get(field.name), &path);
            }
        });
        result
    }

    fn field(
        &self,
        field: &Field,
        target: ValueMut<'_>,
        json: Option<&Json>,
        path: &str,
    ) -> Result<()> {
        match target {
            ValueMut::U32(v) => {
                if let Some(json) = json {
                    *v = json
                        .as_u64()
                        .and_then(|n| u32::try_from(n).ok())
                        .ok_or_else(|| anyhow!("{path}: expected a u32, got {json}"))?;
                }
            }
            ValueMut::U64(v) => {
                if let Some(json) = json {
                    *v = unsigned(field, json)
                        .ok_or_else(|| anyhow!("{path}: expected a u64, got {json}"))?;
                }
            }
            ValueMut::F64(v) => {
                if let Some(number) = self.number(json, path)? {
                    *v = number;
                }
            }
            ValueMut::Components(values) => {
                let names = match field.shape {
                    Shape::Components(components) => components.names,
                    _ => &[],
                };
                let object = optional_object(json, path)?;
                for (name, v) in names.iter().zip(values) {
                    if let Some(number) =
                        self.number(object.and_then(|o| o.get(*name)), &join(path, name))?
                    {
                        *v = number;
                    }
                }
            }
            ValueMut::Text(bytes) => {
                if let Some(json) = json {
                    let text = json
                        .as_str()
                        .ok_or_else(|| anyhow!("{path}: expected text, got {json}"))?;
                    describe::set_text(bytes, text);
                }
            }
            ValueMut::Part(part) => {
                // An absent part reads as an empty one: its fields keep their defaults, or
                // take the non-finite values named for them.
                let empty = Map::new();
                let object = optional_object(json, path)?.unwrap_or(&empty);
                self.fields(part, object, path)?;
            }
            ValueMut::Parts(items, count) => {
                let entries = match json {
                    None => &[][..],
                    Some(Json::Array(entries)) => entries.as_slice(),
                    Some(other) => bail!("{path}: expected an array, got {other}"),
                };
                let read = entries.len().min(items.capacity());
                for (index, entry) in entries.iter().take(read).enumerate() {
                    let path = join(path, &index.to_string());
                    let object = entry
                        .as_object()
                        .ok_or_else(|| anyhow!("{path}: expected an object, got {entry}"))?;
                    if let Some(item) = items.item_mut(index) {
                        self.fields(item, object, &path)?;
                    }
                }
                // A count beyond the entries present would make readers index garbage.
                if let Some(count) = count {
                    *count = (*count).min(u32::try_from(read).unwrap_or(u32::MAX));
                }
            }
        }
        Ok(())
    }

    /// A number: present, or named as non-finite, or neither (then `None`: the default stays).
    fn number(&self, json: Option<&Json>, path: &str) -> Result<Option<f64>> {
        let spelled_out = |text: &str| {
            unspelled(text).ok_or_else(|| anyhow!("{path}: expected a number, \"NaN\", \"Infinity\" or \"-Infinity\", got \"{text}\""))
        };
        match json {
            None => match self.non_finite.and_then(|names| names.get(path)) {
                None => Ok(None),
                Some(Json::String(text)) => spelled_out(text).map(Some),
                Some(other) => bail!("{NON_FINITE}.{path}: expected text, got {other}"),
            },
            Some(Json::Number(n)) => n
                .as_f64()
                .map(Some)
                .ok_or_else(|| anyhow!("{path}: {n} is not a number")),
            // What older recordings, and other JSON writers, make of a non-finite number.
            Some(Json::String(text)) => spelled_out(text).map(Some),
            Some(Json::Null) => Ok(Some(f64::NAN)),
            Some(other) => bail!("{path}: expected a number, got {other}"),
        }
    }
}

/// A `u64`; a sequence number that may mean none also reads -1 (any negative) as none.
fn unsigned(field: &Field, json: &Json) -> Option<u64> {
    match (field.role, json.as_i64()) {
        (Role::SeqOrNone, Some(n)) if n < 0 => Some(u64::MAX),
        _ => json.as_u64(),
    }
}

fn optional_object<'j>(
    json: Option<&'j Json>,
    path: &str,
) -> Result<Option<&'j Map<String, Json>>> {
    match json {
        None => Ok(None),
        Some(Json::Object(object)) => Ok(Some(object)),
        Some(other) => bail!("{path}: expected an object, got {other}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::{
        action_flags, command_flags, status, ActionCommand, ActionKind, ActionOutcome,
        ActionParams, ActionStatus, EndReason, JointState, LinkDiagnostics, ObjectPoses, Pose,
        RobotState, Twist, TwistCommand, Wrench,
    };

    fn round_trip<T: Described>(message: &T) -> T {
        from_json(&to_json(message).unwrap()).unwrap()
    }

    fn text<T: Described>(message: &T) -> String {
        String::from_utf8(to_json(message).unwrap()).unwrap()
    }

    fn state() -> RobotState {
        RobotState {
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
        }
    }

    // The form itself, spelled out: Foxglove's conventions, the readable fields beside the
    // raw ones, -1 for none, the bench stamp left out.
    #[test]
    fn a_state_is_written_in_the_recorded_form() {
        let expected = concat!(
            r#"{"seq":12,"stamp_ns":12000000,"#,
            r#""tcp_pose":{"position":{"x":0.1,"y":-0.2,"z":0.3},"#,
            r#""orientation":{"x":0.0,"y":0.0,"z":0.38268343236508984,"w":0.9238795325112867}},"#,
            r#""tcp_twist":{"linear":{"x":1e-17,"y":2.5,"z":-3.0},"angular":{"x":0.0,"y":0.0,"z":0.1}},"#,
            r#""wrench":{"force":{"x":1.0,"y":-2.0,"z":3.25},"torque":{"x":0.0,"y":0.0,"z":-0.004}},"#,
            r#""wrench_frame":1,"wrench_frame_name":"tool","status":17,"#,
            r#""status_flags":{"holding":true,"command_stale":false,"command_rejected":false,"#,
            r#""command_clamped":false,"simulated":true,"shutting_down":false,"#,
            r#""protective_stop":false,"workspace_clamped":false,"answer_missed":false},"#,
            r#""applied_command_seq":-1,"commands_missed":3,"commands_clamped":1,"commands_rejected":2,"#,
            r#""workspace_clamped":0,"#,
            r#""protective_stop":{"axis":0,"axis_name":"none","value":0.0,"limit":0.0}}"#
        );
        assert_eq!(
            text(&RobotState {
                sent_ns: 99,
                ..state()
            }),
            expected
        );
    }

    #[test]
    fn commands_and_reports_carry_their_readable_names() {
        let command = TwistCommand {
            seq: 5,
            frame: 0,
            flags: command_flags::HOLD,
            ..Default::default()
        };
        let written = text(&command);
        assert!(
            written.contains(r#""frame":0,"frame_name":"world","flags":1,"hold":true}"#),
            "{written}"
        );
        let action = ActionCommand {
            kind: ActionKind::Push as u32,
            flags: action_flags::ALIGN,
            ..Default::default()
        };
        let written = text(&action);
        assert!(
            written.contains(
                r#""kind":3,"kind_name":"push","flags":1,"align":true,"params":{"speed":0.0"#
            ),
            "{written}"
        );
        let mut report = ActionStatus {
            outcome: 7,
            reason: EndReason::Timeout as u32,
            ..Default::default()
        };
        report.set_detail("x");
        let written = text(&report);
        assert!(
            written.contains(
                r#""outcome":7,"outcome_name":"unknown","reason":6,"reason_name":"timeout""#
            ),
            "{written}"
        );
        assert!(written.ends_with(r#""detail":"x"}"#), "{written}");
    }

    #[test]
    fn every_message_survives_the_round_trip() {
        let state = state();
        assert_eq!(round_trip(&state), state);
        let applied = RobotState {
            applied_command_seq: 11,
            ..state
        };
        assert_eq!(round_trip(&applied), applied);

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
        assert_eq!(round_trip(&command), command);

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
        assert_eq!(round_trip(&action), action);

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
        assert_eq!(round_trip(&report), report);

        let mut objects = ObjectPoses {
            seq: 9,
            stamp_ns: 9_000_000,
            count: 2,
            ..Default::default()
        };
        objects.poses[1].position = [0.0, 0.3, 0.025];
        assert_eq!(round_trip(&objects), objects);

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
            foreign: 5,
            commands_missed: 2,
            commanded_tcp: Pose {
                position: [0.1, -0.2, 0.3],
                orientation: [0.0, 0.0, 0.0, 1.0],
            },
            last_fallback: 7,
            reserved: 0,
        };
        assert_eq!(round_trip(&link), link);

        let joints = JointState {
            seq: 3,
            stamp_ns: 3_000_000,
            position: [0.1, -0.2, 0.3, 1.4, -0.5, 0.6, -2.7],
            commanded_position: [0.125, -0.25, 0.3125, 1.375, -0.5, 0.5, -2.75],
            torque: [1.5, -30.25, 2.0, 12.5, -0.75, 0.5, 0.125],
            external_torque: [0.25, -1.0, 0.0, 3.5, 0.0, -0.5, 0.3],
        };
        assert_eq!(round_trip(&joints), joints);
        assert!(
            text(&joints).contains(
                r#""position":{"a1":0.1,"a2":-0.2,"a3":0.3,"a4":1.4,"a5":-0.5,"a6":0.6,"a7":-2.7}"#
            ),
            "{}",
            text(&joints)
        );
    }

    #[test]
    fn non_finite_values_are_named_beside_and_keep_their_kind() {
        let mut objects = ObjectPoses {
            count: 2,
            ..Default::default()
        };
        objects.poses[1].orientation[3] = f64::NAN;
        let command = TwistCommand {
            twist: Twist {
                linear: [f64::NAN, f64::INFINITY, f64::NEG_INFINITY],
                angular: [0.0; 3],
            },
            ..Default::default()
        };
        let written = text(&command);
        assert!(
            written.contains(r#""twist":{"linear":{},"angular""#),
            "{written}"
        );
        assert!(
            written.ends_with(r#""non_finite":{"twist.linear.x":"NaN","twist.linear.y":"Infinity","twist.linear.z":"-Infinity"}}"#),
            "{written}"
        );
        let back = round_trip(&command);
        assert!(back.twist.linear[0].is_nan());
        assert_eq!(back.twist.linear[1..], [f64::INFINITY, f64::NEG_INFINITY]);
        assert!(text(&objects).contains(r#""non_finite":{"poses.1.orientation.w":"NaN"}"#));
        assert!(round_trip(&objects).poses[1].orientation[3].is_nan());
        let report = ActionStatus {
            max_force: f64::INFINITY,
            ..Default::default()
        };
        assert_eq!(round_trip(&report).max_force, f64::INFINITY);
    }

    #[test]
    fn older_spellings_still_read_and_bad_values_are_refused_by_path() {
        let old = r#"{"twist":{"linear":{"x":"NaN","y":"Infinity","z":null}},"frame":1}"#;
        let command: TwistCommand = from_json(old.as_bytes()).unwrap();
        assert!(command.twist.linear[0].is_nan());
        assert_eq!(command.twist.linear[1], f64::INFINITY);
        assert!(command.twist.linear[2].is_nan());
        assert_eq!(command.frame, 1);
        let bad = |text: &str| {
            format!(
                "{:#}",
                from_json::<TwistCommand>(text.as_bytes()).unwrap_err()
            )
        };
        assert!(bad(r#"{"twist":{"linear":{"x":"fast"}}}"#).contains("twist.linear.x"));
        assert!(bad(r#"{"frame":-1}"#).contains("frame: expected a u32"));
        assert!(bad(r#"{"seq":1.5}"#).contains("seq"));
        assert!(bad(r#"[1]"#).contains("not a JSON object"));
        assert!(bad(r#"{"non_finite":{"twist.angular.z":"huge"}}"#).contains("twist.angular.z"));
    }

    #[test]
    fn a_field_missing_from_an_older_recording_reads_as_its_default() {
        let action: ActionCommand = from_json(br#"{"seq":2,"params":{"speed":0.5}}"#).unwrap();
        assert_eq!(action.seq, 2);
        assert_eq!(action.params.speed, 0.5);
        assert_eq!(action.params.wrench_filter_hz, 0.0);
        let state: RobotState = from_json(br#"{"seq":1}"#).unwrap();
        assert_eq!(state.tcp_pose.orientation, [0.0, 0.0, 0.0, 1.0]);
    }

    #[test]
    fn a_count_beyond_the_entries_present_is_cut() {
        let text = r#"{"seq":1,"stamp_ns":2,"count":9,"poses":[]}"#;
        let objects: ObjectPoses = from_json(text.as_bytes()).unwrap();
        assert_eq!(objects.count, 0);
    }
}
