//! The JSON Schema of each channel, which tells Foxglove (and any MCAP reader) the fields,
//! their types and units.
//!
//! Every nested object is spelled out inline, without `$ref`, and every field has a single
//! `type`: viewers build their field lists from the schema and not all of them resolve
//! references or type unions. The schemas describe exactly what [`crate::json`] writes; a
//! test checks the two against each other.

use serde_json::{json, Map, Value};

use shared_types::{ActionKind, EndReason};

use crate::channel::Channel;
use crate::json::PARAMS;

/// The MCAP schema encoding of every channel.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// The MCAP message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";

fn number(description: &str) -> Value {
    json!({ "type": "number", "description": description })
}

fn integer(description: &str) -> Value {
    json!({ "type": "integer", "description": description })
}

fn string(description: &str) -> Value {
    json!({ "type": "string", "description": description })
}

fn boolean(description: &str) -> Value {
    json!({ "type": "boolean", "description": description })
}

fn object(title: &str, description: &str, fields: Vec<(&str, Value)>) -> Value {
    let required: Vec<&str> = fields.iter().map(|(name, _)| *name).collect();
    let properties: Map<String, Value> = fields
        .into_iter()
        .map(|(name, schema)| (name.to_string(), schema))
        .collect();
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

fn vector3(description: &str, unit: &str) -> Value {
    object(
        "Vector3",
        description,
        vec![
            ("x", number(unit)),
            ("y", number(unit)),
            ("z", number(unit)),
        ],
    )
}

fn pose(description: &str) -> Value {
    object(
        "Pose",
        description,
        vec![
            ("position", vector3("Origin in the world frame", "m")),
            (
                "orientation",
                object(
                    "Quaternion",
                    "Orientation as a unit quaternion",
                    vec![
                        ("x", number("")),
                        ("y", number("")),
                        ("z", number("")),
                        ("w", number("")),
                    ],
                ),
            ),
        ],
    )
}

fn code(description: &str) -> Value {
    integer(description)
}

fn robot_state() -> Vec<(&'static str, Value)> {
    vec![
        ("seq", integer("Cycle number, +1 per cycle")),
        (
            "stamp_ns",
            integer("Plant time, ns since the plant started"),
        ),
        ("tcp_pose", pose("Tool centre point in the world frame")),
        (
            "tcp_twist",
            object(
                "Twist",
                "Velocity of the TCP in the world frame",
                vec![
                    ("linear", vector3("Linear velocity", "m/s")),
                    ("angular", vector3("Angular velocity", "rad/s")),
                ],
            ),
        ),
        (
            "wrench",
            object(
                "Wrench",
                "Wrench the environment applies to the tool, in wrench_frame",
                vec![
                    ("force", vector3("Force", "N")),
                    ("torque", vector3("Torque about the frame origin", "N·m")),
                ],
            ),
        ),
        ("wrench_frame", code("Frame code: 0 world, 1 tool")),
        ("wrench_frame_name", string("world, tool or unknown")),
        ("status", integer("Status bits")),
        (
            "status_flags",
            object(
                "StatusFlags",
                "The status bits one by one",
                vec![
                    ("holding", boolean("Held still instead of a command")),
                    (
                        "command_stale",
                        boolean("Newest command too old or missing"),
                    ),
                    ("command_rejected", boolean("Newest command rejected")),
                    (
                        "command_clamped",
                        boolean("Newest command clamped to the limits"),
                    ),
                    ("simulated", boolean("The plant is a simulation")),
                    ("shutting_down", boolean("The plant's last state")),
                ],
            ),
        ),
        (
            "applied_command_seq",
            integer("seq of the command applied in the previous cycle, -1 if none"),
        ),
        (
            "commands_missed",
            integer("Cycles held for want of a fresh command"),
        ),
        (
            "commands_clamped",
            integer("Commands clamped to the limits"),
        ),
        ("commands_rejected", integer("Commands rejected as invalid")),
    ]
}

fn twist_command() -> Vec<(&'static str, Value)> {
    vec![
        ("seq", integer("Command number, +1 per command")),
        (
            "answers_state",
            integer("seq of the state it was computed from"),
        ),
        ("action_seq", integer("seq of the action being executed")),
        (
            "twist",
            object(
                "Twist",
                "Desired TCP velocity, in frame",
                vec![
                    ("linear", vector3("Linear velocity", "m/s")),
                    ("angular", vector3("Angular velocity", "rad/s")),
                ],
            ),
        ),
        ("frame", code("Frame code: 0 world, 1 tool")),
        ("frame_name", string("world, tool or unknown")),
        ("flags", integer("Command flag bits")),
        (
            "hold",
            boolean("The controller asks the plant to hold still"),
        ),
    ]
}

/// "0 idle, 1 reach, ..." for every code the message types know.
fn action_codes() -> String {
    (0..64)
        .filter_map(|code| {
            let kind = ActionKind::try_from(code).ok()?;
            Some(format!("{code} {}", kind.name()))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// "0 not ended, 1 support contact, ..." likewise.
fn reason_codes() -> String {
    (0..64)
        .filter_map(|code| {
            let reason = EndReason::try_from(code).ok()?;
            Some(format!("{code} {}", reason.describe()))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn action_command() -> Vec<(&'static str, Value)> {
    let params = PARAMS
        .iter()
        .map(|field| (field.name, number(field.description)))
        .collect();
    vec![
        ("seq", integer("Action number, +1 per action, from 1")),
        ("kind", code(&format!("Action code: {}", action_codes()))),
        ("kind_name", string("Action name")),
        ("flags", integer("Action flag bits")),
        ("align", boolean("Torque-based alignment enabled")),
        (
            "params",
            object("ActionParams", "Parameters of the action", params),
        ),
    ]
}

fn action_status() -> Vec<(&'static str, Value)> {
    vec![
        ("action_seq", integer("seq of the action reported on")),
        (
            "state_seq",
            integer("seq of the state at which it happened"),
        ),
        ("outcome", code("Outcome code: 0 started, 1 done, 2 failed")),
        ("outcome_name", string("started, done, failed or unknown")),
        (
            "reason",
            code(&format!("End reason code: {}", reason_codes())),
        ),
        ("reason_name", string("End reason in words")),
        ("max_force", number("Largest |F| during the action, N")),
        (
            "max_torque_z",
            number("Largest |tau_z| during the action, N·m"),
        ),
        ("travelled", number("Distance travelled in the plane, m")),
        (
            "detail",
            string("What exactly went wrong, for failures (may be empty)"),
        ),
    ]
}

fn object_poses() -> Vec<(&'static str, Value)> {
    vec![
        ("seq", integer("seq of the robot state of the same cycle")),
        ("stamp_ns", integer("Plant time, ns")),
        ("count", integer("Number of objects")),
        (
            "poses",
            json!({
                "type": "array",
                "description": "World-frame poses of the objects, in scene order",
                "items": pose("Pose of one object"),
            }),
        ),
    ]
}

fn link_diagnostics() -> Vec<(&'static str, Value)> {
    vec![
        ("seq", integer("seq of the robot state of the same cycle")),
        (
            "stamp_ns",
            integer("Driver time, ns since the driver started"),
        ),
        (
            "state",
            integer("Interface state (FRI: 1 monitor, 2 command)"),
        ),
        (
            "quality",
            integer("Link quality (FRI: 0 unacceptable .. 3 perfect)"),
        ),
        (
            "answer_rate",
            number("Fraction of the last 100 packets answered in time"),
        ),
        ("latency", number("Mean answer latency, s")),
        ("jitter", number("Latency jitter, s")),
        ("misses", integer("Packets missed since the link came up")),
        ("malformed", integer("Datagrams that failed to decode")),
        (
            "commands_missed",
            integer("Cycles held for want of a fresh command"),
        ),
        (
            "last_fallback",
            integer("Why command mode was last left (0: never)"),
        ),
    ]
}

/// The JSON Schema of `channel`'s messages.
pub fn schema(channel: Channel) -> Value {
    let (description, fields) = match channel {
        Channel::RobotState => ("What the plant measured in one cycle", robot_state()),
        Channel::TwistCommand => ("The controller's answer to one state", twist_command()),
        Channel::ActionCommand => ("The order to start one action", action_command()),
        Channel::ActionStatus => ("The start or end of an action", action_status()),
        Channel::ObjectPoses => ("Ground-truth object poses", object_poses()),
        Channel::LinkDiagnostics => ("Health of the robot link", link_diagnostics()),
    };
    let mut value = object(channel.schema_name(), description, fields);
    if let Value::Object(map) = &mut value {
        map.insert(
            "$schema".to_string(),
            json!("https://json-schema.org/draft/2020-12/schema"),
        );
    }
    value
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::channel::Sample;
    use shared_types::{
        ActionCommand, ActionStatus, LinkDiagnostics, ObjectPoses, RobotState, TwistCommand,
    };

    /// Whether `value` matches `schema` exactly: same types, every property present and
    /// nothing more. Returns the first mismatch's path.
    fn mismatch(schema: &Value, value: &Value, path: &str) -> Option<String> {
        let kind = schema["type"].as_str().unwrap_or("?");
        let fits = match kind {
            "number" => value.is_number(),
            "integer" => value.is_i64() || value.is_u64(),
            "string" => value.is_string(),
            "boolean" => value.is_boolean(),
            "array" => value.is_array(),
            "object" => value.is_object(),
            _ => false,
        };
        if !fits {
            return Some(format!("{path}: expected {kind}, got {value}"));
        }
        match kind {
            "object" => {
                let properties = schema["properties"].as_object()?;
                let fields = value.as_object()?;
                if let Some(extra) = fields.keys().find(|k| !properties.contains_key(*k)) {
                    return Some(format!("{path}.{extra}: not in the schema"));
                }
                properties
                    .iter()
                    .find_map(|(name, sub)| match fields.get(name) {
                        Some(v) => mismatch(sub, v, &format!("{path}.{name}")),
                        None => Some(format!("{path}.{name}: missing")),
                    })
            }
            "array" => value
                .as_array()?
                .iter()
                .enumerate()
                .find_map(|(i, v)| mismatch(&schema["items"], v, &format!("{path}[{i}]"))),
            _ => None,
        }
    }

    #[test]
    fn the_schemas_describe_what_is_written() {
        let mut objects = ObjectPoses {
            count: 2,
            ..Default::default()
        };
        objects.poses[1].position = [0.5, 0.25, 0.0];
        let samples = [
            Sample::State(RobotState {
                applied_command_seq: u64::MAX,
                ..Default::default()
            }),
            Sample::Command(TwistCommand::default()),
            Sample::Action(ActionCommand::default()),
            Sample::Status(ActionStatus::default()),
            Sample::Objects(objects),
            Sample::Link(LinkDiagnostics::default()),
        ];
        for sample in samples {
            let value: Value = serde_json::from_slice(&crate::sink::encode(&sample)).unwrap();
            let schema = schema(sample.channel());
            assert_eq!(schema["title"], sample.channel().schema_name());
            if let Some(problem) = mismatch(&schema, &value, sample.channel().leaf()) {
                panic!("{problem}");
            }
        }
    }
}
