//! Every field of every message reaches every form: the JSON written, its schema, the CSV
//! columns, and the way back. The messages are filled so that each leaf has a value of its
//! own; a form that dropped, misplaced or misnamed a field would show a missing or a wrong
//! value at that field's path. A message grown by a field is checked the same way, so adding
//! a field needs no edit of any form.

use serde_json::Value as Json;
use shared_types::describe::{self, Described, Entries, Fields, Leaf, ValueMut};
use shared_types::{
    ActionCommand, ActionStatus, Frame, JointState, LinkDiagnostics, ObjectPoses, RobotState,
    TwistCommand,
};

use crate::csv::columns;
use crate::json::{from_json, to_json};
use crate::schema::message_schema;

/// Give every leaf of `message` a value no other leaf has; counted arrays get two entries.
fn distinct(message: &mut dyn Fields, next: &mut u32) {
    message.visit_mut(&mut |_, value| {
        *next += 1;
        match value {
            ValueMut::U32(v) => *v = *next,
            ValueMut::U64(v) => *v = u64::from(*next) * 1_000_000_007,
            ValueMut::F64(v) => *v = f64::from(*next) + 0.5,
            ValueMut::Components(values) => {
                for v in values {
                    *next += 1;
                    *v = f64::from(*next) + 0.25;
                }
            }
            ValueMut::Text(bytes) => describe::set_text(bytes, &format!("text {next}")),
            ValueMut::Part(part) => distinct(part, next),
            ValueMut::Parts(items, count) => {
                // Entries past the count are not recorded: they keep their default.
                let filled = match count {
                    Some(count) => {
                        *count = 2;
                        2
                    }
                    None => items.capacity(),
                };
                for index in 0..filled {
                    if let Some(item) = items.item_mut(index) {
                        distinct(item, next);
                    }
                }
            }
        }
    });
}

/// Set the fields recordings leave out (all integers) to zero, as reading back leaves them.
fn unrecorded_to_zero(message: &mut dyn Fields) {
    message.visit_mut(&mut |field, value| match value {
        ValueMut::U32(v) if !field.role.recorded() => *v = 0,
        ValueMut::U64(v) if !field.role.recorded() => *v = 0,
        ValueMut::Part(part) => unrecorded_to_zero(part),
        ValueMut::Parts(items, _) => {
            for index in 0..items.capacity() {
                if let Some(item) = items.item_mut(index) {
                    unrecorded_to_zero(item);
                }
            }
        }
        _ => {}
    });
}

/// The JSON value at a dotted path (numbers index arrays).
fn at<'a>(json: &'a Json, path: &str) -> Option<&'a Json> {
    path.split('.').try_fold(json, |node, step| match node {
        Json::Array(entries) => entries.get(step.parse::<usize>().ok()?),
        _ => node.get(step),
    })
}

/// The schema of the property at a dotted path.
fn schema_at<'a>(schema: &'a Json, path: &str) -> Option<&'a Json> {
    path.split('.').try_fold(schema, |node, step| {
        if node["type"] == "array" {
            step.parse::<usize>().ok().map(|_| &node["items"])
        } else {
            node["properties"].get(step)
        }
    })
}

fn json_holds(json: &Json, leaf: Leaf<'_>) -> bool {
    match leaf {
        Leaf::U32(v) => json.as_u64() == Some(u64::from(v)),
        Leaf::U64(v) => json.as_u64() == Some(v),
        Leaf::F64(v) => json.as_f64() == Some(v),
        Leaf::Text(text) => json.as_str() == Some(text),
        Leaf::Blank => false,
    }
}

/// Check every form of `T` against its description; returns how many leaves were checked.
fn every_form_carries_every_leaf<T: Described + Clone + PartialEq + std::fmt::Debug>(
    title: &str,
) -> usize {
    let mut message = T::default();
    distinct(&mut message, &mut 0);
    let written: Json = serde_json::from_slice(&to_json(&message).unwrap()).unwrap();
    let schema = message_schema(title, T::RECORD);
    let mut csv = Vec::new();
    columns(&message, describe::widest(&message), &mut |name, cell| {
        csv.push((name(), cell))
    });
    let mut checked = 0;
    describe::leaves(&message, Entries::Valid, &mut |path, _, leaf| {
        let path = path.dotted();
        let value = at(&written, &path);
        assert!(
            value.is_some_and(|v| json_holds(v, leaf)),
            "{title}: JSON has {value:?} at {path}, not {leaf:?}"
        );
        let kind = schema_at(&schema, &path).map(|s| s["type"].clone());
        let expected = match leaf {
            Leaf::U32(_) | Leaf::U64(_) => "integer",
            Leaf::F64(_) => "number",
            _ => "string",
        };
        assert_eq!(
            kind,
            Some(Json::from(expected)),
            "{title}: schema at {path}"
        );
        let cell = csv
            .iter()
            .find(|(name, _)| *name == path)
            .map(|(_, cell)| cell.as_str());
        let shown = match leaf {
            Leaf::U32(v) => v.to_string(),
            Leaf::U64(v) => v.to_string(),
            Leaf::F64(v) => v.to_string(),
            Leaf::Text(text) => text.to_string(),
            Leaf::Blank => String::new(),
        };
        assert_eq!(cell, Some(shown.as_str()), "{title}: CSV column {path}");
        checked += 1;
    });
    // Back from JSON: every recorded field as it was, the local ones at their default.
    let mut expected = message.clone();
    unrecorded_to_zero(&mut expected);
    assert_eq!(
        from_json::<T>(&to_json(&message).unwrap()).unwrap(),
        expected,
        "{title}"
    );
    checked
}

#[test]
fn every_message_field_is_in_every_form() {
    let leaves = [
        every_form_carries_every_leaf::<RobotState>("RobotState"),
        every_form_carries_every_leaf::<TwistCommand>("TwistCommand"),
        every_form_carries_every_leaf::<ActionCommand>("ActionCommand"),
        every_form_carries_every_leaf::<ActionStatus>("ActionStatus"),
        every_form_carries_every_leaf::<ObjectPoses>("ObjectPoses"),
        every_form_carries_every_leaf::<LinkDiagnostics>("LinkDiagnostics"),
        every_form_carries_every_leaf::<JointState>("JointState"),
    ];
    // 2 + 7 + 6 + 6 + 6 + 1 + 3; 3 + 6 + 2; 3 + 20; 9; 3 + 2 x 7; 12 + 7; 2 + 4 x 7.
    assert_eq!(leaves, [31, 11, 23, 9, 17, 19, 30]);
}

#[test]
fn local_fields_stay_out_of_every_form() {
    let mut state = RobotState::default();
    distinct(&mut state, &mut 0);
    let written: Json = serde_json::from_slice(&to_json(&state).unwrap()).unwrap();
    assert!(written.get("sent_ns").is_none());
    let schema = message_schema("s", RobotState::RECORD);
    assert!(schema["properties"].get("sent_ns").is_none());
    let mut names = Vec::new();
    columns(&state, 0, &mut |name, _| names.push(name()));
    assert!(!names.contains(&"sent_ns".to_string()));
    let objects: Json = serde_json::from_slice(&to_json(&ObjectPoses::default()).unwrap()).unwrap();
    assert!(objects.get("reserved").is_none());
}

/// A state as it would be with two more fields: one plain, one a code.
#[derive(Debug, Clone, Copy, Default, PartialEq, Described)]
#[describe(about = "A state grown by two fields")]
struct GrownState {
    #[describe(about = "The state as it is")]
    state: RobotState,
    #[describe(about = "A measurement added later, N")]
    added: f64,
    #[describe(about = "A frame code added later", code = Frame::CODE)]
    added_frame: u32,
}

#[test]
fn a_field_added_to_a_message_shows_up_in_every_form() {
    assert_eq!(
        every_form_carries_every_leaf::<GrownState>("GrownState"),
        31 + 2
    );
    let grown = GrownState {
        added_frame: 1,
        ..Default::default()
    };
    let written = String::from_utf8(to_json(&grown).unwrap()).unwrap();
    assert!(
        written.ends_with(r#""added":0.0,"added_frame":1,"added_frame_name":"tool"}"#),
        "{written}"
    );
    let schema = message_schema("g", GrownState::RECORD);
    assert_eq!(
        schema["properties"]["added"]["description"],
        "A measurement added later, N"
    );
    assert_eq!(schema["properties"]["added_frame_name"]["type"], "string");
}
