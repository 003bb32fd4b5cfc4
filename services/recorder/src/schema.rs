//! The JSON Schema of each channel, which tells Foxglove (and any MCAP reader) the fields,
//! their types and units: walked from the message's one description, as the JSON form is, so
//! the two describe the same fields by construction (and a test checks what is written).
//!
//! Every nested object is spelled out inline, without `$ref`, and every field has a single
//! `type`: viewers build their field lists from the schema and Foxglove's reader refuses
//! references and type unions. So a number field is of type `number` and not required: a
//! non-finite value is left out and named in the `non_finite` object (see [`crate::json`]).

use serde_json::{json, Map, Value};
use shared_types::describe::{Field, Record, Role, Shape};

use crate::channel::Channel;
use crate::json::NON_FINITE;

/// The MCAP schema encoding of every channel.
pub const SCHEMA_ENCODING: &str = "jsonschema";
/// The MCAP message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "json";

/// One property of an object: its name, schema, and whether every message has it.
struct Property {
    name: String,
    schema: Value,
    required: bool,
}

impl Property {
    fn new(name: impl Into<String>, schema: Value, required: bool) -> Self {
        Self {
            name: name.into(),
            schema,
            required,
        }
    }
}

fn typed(kind: &str, description: &str) -> Value {
    json!({ "type": kind, "description": description })
}

fn object(title: &str, description: &str, properties: Vec<Property>) -> Value {
    let required: Vec<&str> = properties
        .iter()
        .filter(|p| p.required)
        .map(|p| p.name.as_str())
        .collect();
    let required = json!(required);
    let properties: Map<String, Value> =
        properties.into_iter().map(|p| (p.name, p.schema)).collect();
    json!({
        "title": title,
        "description": description,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

fn properties(record: &Record) -> Vec<Property> {
    record
        .fields
        .iter()
        .filter(|f| f.role.recorded())
        .flat_map(field)
        .collect()
}

/// The properties one field becomes: itself, and its readable companions.
fn field(field: &Field) -> Vec<Property> {
    let about = field.about;
    let main = match field.shape {
        Shape::U32 | Shape::U64 => match field.role {
            Role::Code(code) => {
                let known: Vec<String> = code
                    .known()
                    .map(|(code, name)| format!("{code} {name}"))
                    .collect();
                typed("integer", &format!("{about}: {}", known.join(", ")))
            }
            _ => typed("integer", about),
        },
        Shape::F64 => return vec![Property::new(field.name, typed("number", about), false)],
        Shape::Components(components) => {
            let numbers = components
                .names
                .iter()
                .map(|name| Property::new(*name, typed("number", field.unit), false))
                .collect();
            object(components.title, about, numbers)
        }
        Shape::Text { .. } => typed("string", about),
        Shape::Part(record) => object(record.name, about, properties(record)),
        Shape::Parts { record, .. } => json!({
            "type": "array",
            "description": about,
            "items": object(record.name, field.item, properties(record)),
        }),
    };
    let mut out = vec![Property::new(field.name, main, true)];
    match field.role {
        Role::Code(code) => out.push(Property::new(
            format!("{}_name", field.name),
            typed("string", code.name_about),
            true,
        )),
        Role::Flags(flags) => {
            let bits = flags
                .bits
                .iter()
                .map(|bit| Property::new(bit.name, typed("boolean", bit.about), true));
            match &flags.group {
                Some(group) => out.push(Property::new(
                    group.name,
                    object(group.title, group.about, bits.collect()),
                    true,
                )),
                None => out.extend(bits),
            }
        }
        _ => {}
    }
    out
}

/// The `non_finite` object: present only when a number was not finite.
fn non_finite() -> Property {
    let schema = json!({
        "type": "object",
        "description": "The numbers that were NaN or infinite, by dotted path: JSON has no such \
                        numbers, so each is left out where it belongs and named here",
        "properties": {},
        "additionalProperties": {
            "type": "string",
            "enum": ["NaN", "Infinity", "-Infinity"],
        },
    });
    Property::new(NON_FINITE, schema, false)
}

/// The JSON Schema of `channel`'s messages.
pub fn schema(channel: Channel) -> Value {
    message_schema(channel.schema_name(), channel.record())
}

/// The JSON Schema of the messages `record` describes, titled `title`.
pub(crate) fn message_schema(title: &str, record: &Record) -> Value {
    let mut fields = properties(record);
    fields.push(non_finite());
    let mut value = object(title, record.about, fields);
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
        ActionCommand, ActionStatus, JointState, LinkDiagnostics, ObjectPoses, RobotState, Twist,
        TwistCommand,
    };

    /// The first way in which `value` does not match `schema`: a wrong type, a required
    /// property missing, a property the schema does not name, a string outside its `enum`.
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
        if let Some(allowed) = schema["enum"].as_array() {
            if !allowed.contains(value) {
                return Some(format!("{path}: {value} is not one of {allowed:?}"));
            }
        }
        match kind {
            "object" => object_mismatch(schema, value.as_object()?, path),
            "array" => value
                .as_array()?
                .iter()
                .enumerate()
                .find_map(|(i, v)| mismatch(&schema["items"], v, &format!("{path}[{i}]"))),
            _ => None,
        }
    }

    fn object_mismatch(schema: &Value, fields: &Map<String, Value>, path: &str) -> Option<String> {
        let properties = schema["properties"].as_object()?;
        let required = schema["required"].as_array().cloned().unwrap_or_default();
        if let Some(missing) = required
            .iter()
            .filter_map(Value::as_str)
            .find(|name| !fields.contains_key(*name))
        {
            return Some(format!("{path}.{missing}: required, missing"));
        }
        fields.iter().find_map(|(name, v)| {
            let sub = match properties.get(name) {
                Some(sub) => sub,
                None if schema["additionalProperties"].is_object() => {
                    &schema["additionalProperties"]
                }
                None => return Some(format!("{path}.{name}: not in the schema")),
            };
            mismatch(sub, v, &format!("{path}.{name}"))
        })
    }

    fn samples() -> Vec<Sample> {
        let mut objects = ObjectPoses {
            count: 2,
            ..Default::default()
        };
        objects.poses[1].position = [0.5, 0.25, 0.0];
        let mut bad_objects = objects;
        bad_objects.poses[0].orientation[0] = f64::NAN;
        let bad_command = TwistCommand {
            twist: Twist {
                linear: [f64::NAN, f64::INFINITY, f64::NEG_INFINITY],
                angular: [0.0; 3],
            },
            ..Default::default()
        };
        let bad_link = LinkDiagnostics {
            jitter: f64::NAN,
            ..Default::default()
        };
        let joints = JointState {
            position: [0.1, -0.2, 0.3, 1.4, -0.5, 0.6, -2.7],
            ..Default::default()
        };
        let mut bad_joints = joints;
        bad_joints.external_torque[6] = f64::NAN;
        vec![
            Sample::State(RobotState {
                applied_command_seq: u64::MAX,
                ..Default::default()
            }),
            Sample::State(RobotState {
                wrench_frame: 7,
                ..Default::default()
            }),
            Sample::Command(TwistCommand::default()),
            Sample::Command(bad_command),
            Sample::Action(ActionCommand::default()),
            Sample::Status(ActionStatus::default()),
            Sample::Objects(objects),
            Sample::Objects(bad_objects),
            Sample::Link(LinkDiagnostics::default()),
            Sample::Link(bad_link),
            Sample::Joints(joints),
            Sample::Joints(bad_joints),
        ]
    }

    #[test]
    fn the_schemas_describe_what_is_written_non_finite_numbers_included() {
        for sample in samples() {
            let value: Value = serde_json::from_slice(&crate::out::encode(&sample)).unwrap();
            let schema = schema(sample.channel());
            assert_eq!(schema["title"], sample.channel().schema_name());
            if let Some(problem) = mismatch(&schema, &value, sample.channel().leaf()) {
                panic!("{problem}");
            }
        }
    }

    // What Foxglove's schema reader needs: one `type` per property, no `$ref`, objects with
    // their properties spelled out.
    #[test]
    fn every_property_has_one_type_and_no_reference() {
        fn check(schema: &Value, path: &str) {
            assert!(schema["type"].is_string(), "{path}: {}", schema["type"]);
            assert!(schema.get("$ref").is_none(), "{path}");
            if let Some(properties) = schema["properties"].as_object() {
                for (name, sub) in properties {
                    check(sub, &format!("{path}.{name}"));
                }
            }
            if schema["type"] == "array" {
                check(&schema["items"], &format!("{path}[]"));
            }
        }
        for channel in Channel::ALL {
            check(&schema(channel), channel.leaf());
        }
    }

    #[test]
    fn the_joints_are_objects_of_seven_named_axes_with_their_units() {
        let schema = schema(Channel::JointState);
        for (array, unit) in [
            ("position", "rad"),
            ("commanded_position", "rad"),
            ("torque", "N·m"),
            ("external_torque", "N·m"),
        ] {
            let joints = &schema["properties"][array];
            assert_eq!(joints["title"], "Joints7", "{array}");
            let names: Vec<&str> = joints["properties"]
                .as_object()
                .unwrap()
                .keys()
                .map(String::as_str)
                .collect();
            assert_eq!(names, ["a1", "a2", "a3", "a4", "a5", "a6", "a7"], "{array}");
            assert_eq!(joints["properties"]["a7"]["type"], "number");
            assert_eq!(joints["properties"]["a7"]["description"], unit, "{array}");
        }
    }

    #[test]
    fn a_value_the_schema_does_not_name_is_caught() {
        let schema = schema(Channel::TwistCommand);
        let written: Value =
            serde_json::from_slice(&crate::out::encode(&Sample::Command(Default::default())))
                .unwrap();
        let mut extra = written.clone();
        extra["surprise"] = json!(1);
        assert!(mismatch(&schema, &extra, "c").unwrap().contains("surprise"));
        let mut missing = written.clone();
        missing.as_object_mut().unwrap().remove("frame_name");
        assert!(mismatch(&schema, &missing, "c")
            .unwrap()
            .contains("frame_name"));
        let mut wrong = written;
        wrong["non_finite"] = json!({ "twist.linear.x": "Big" });
        assert!(mismatch(&schema, &wrong, "c").unwrap().contains("Big"));
    }
}
