//! The stack's own messages in ROS 2's form, derived from their one description
//! ([`shared_types::describe`]): `pushstack_msgs/msg/<Name>`, a `std_msgs/Header` first, then
//! every recorded field in declaration order.
//!
//! The same walk over a message's [`Record`] writes its `.msg` definition ([`definition`]) and
//! its CDR encoding ([`Stamped`], through serde), so the two cannot disagree. A part whose
//! fields are those of a standard type (the pose, twist and wrench) is written as that type;
//! codes and status bits become the definition's constants.

use serde::ser::{Error as _, SerializeSeq, SerializeStruct, SerializeTuple};
use serde::{Serialize, Serializer};
use shared_types::describe::{self, Described, Field, Fields, Record, Role, Shape, Value};

use crate::standard::{Header, RosMessage};

/// The package of the stack's own messages.
pub const PACKAGE: &str = "pushstack_msgs";

/// A stack message with its header: the ROS 2 message `pushstack_msgs/msg/<Name>`.
#[derive(Debug, Clone)]
pub struct Stamped<T: Described> {
    /// Stamp and frame.
    pub header: Header,
    /// The message.
    pub message: T,
}

impl<T: Described> Serialize for Stamped<T> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut out = serializer.serialize_struct(T::RECORD.name, 1 + recorded(T::RECORD))?;
        out.serialize_field("header", &self.header)?;
        fields(&self.message, &mut out)?;
        out.end()
    }
}

impl<T: Described> RosMessage for Stamped<T> {
    fn type_name() -> String {
        type_name(T::RECORD)
    }
    fn definition() -> String {
        definition(T::RECORD, true)
    }
}

/// The full ROS 2 type name of a stack message (`pushstack_msgs/msg/RobotState`).
pub fn type_name(record: &Record) -> String {
    match standard_equivalent(record) {
        Some(name) => name.to_string(),
        None => format!("{PACKAGE}/msg/{}", record.name),
    }
}

/// How many fields of `record` the ROS 2 form carries.
fn recorded(record: &Record) -> usize {
    record.fields.iter().filter(|f| f.role.recorded()).count()
}

/// Serialise every recorded field of `value` into `out`, in order.
fn fields<S: SerializeStruct>(value: &dyn Fields, out: &mut S) -> Result<(), S::Error> {
    let mut result = Ok(());
    value.visit(&mut |field, value| {
        if result.is_ok() && field.role.recorded() {
            result = out.serialize_field(field.name, &FieldValue { field, value });
        }
    });
    result
}

/// One field's value, serialised as its ROS 2 type.
struct FieldValue<'a> {
    field: &'static Field,
    value: Value<'a>,
}

impl Serialize for FieldValue<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        match self.value {
            Value::U32(v) => serializer.serialize_u32(v),
            Value::U64(v) => serializer.serialize_u64(v),
            Value::F64(v) => serializer.serialize_f64(v),
            // A Vector3 or Quaternion is a struct of doubles, any other group a fixed array of
            // them: CDR writes both as the doubles in order.
            Value::Components(components) => {
                let mut out = serializer.serialize_tuple(components.len())?;
                for c in components {
                    out.serialize_element(c)?;
                }
                out.end()
            }
            Value::Text(bytes) => serializer.serialize_str(describe::text(bytes)),
            Value::Part(part) => Part(part).serialize(serializer),
            Value::Parts(items, valid) => {
                let Shape::Parts { counted_by, .. } = self.field.shape else {
                    return Err(S::Error::custom("an array of parts without its shape"));
                };
                let part = |index| {
                    items
                        .item(index)
                        .map(Part)
                        .ok_or_else(|| S::Error::custom("an array entry out of range"))
                };
                if counted_by.is_some() {
                    // A counted array is a sequence of its valid entries.
                    let mut out = serializer.serialize_seq(Some(valid))?;
                    for index in 0..valid {
                        out.serialize_element(&part(index)?)?;
                    }
                    out.end()
                } else {
                    let mut out = serializer.serialize_tuple(items.capacity())?;
                    for index in 0..items.capacity() {
                        out.serialize_element(&part(index)?)?;
                    }
                    out.end()
                }
            }
        }
    }
}

/// A nested part, serialised as a struct of its recorded fields.
struct Part<'a>(&'a dyn Fields);

impl Serialize for Part<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let record = self.0.record();
        let mut out = serializer.serialize_struct(record.name, recorded(record))?;
        fields(self.0, &mut out)?;
        out.end()
    }
}

/// The standard type whose fields are exactly those of `record` (names and shapes), if one is:
/// the stack's pose, twist and wrench travel as geometry_msgs'.
pub fn standard_equivalent(record: &Record) -> Option<&'static str> {
    let components = |field: &Field| match field.shape {
        Shape::Components(c) => Some(c.title),
        _ => None,
    };
    let shape: Vec<(&str, Option<&str>)> = record
        .fields
        .iter()
        .filter(|f| f.role.recorded())
        .map(|f| (f.name, components(f)))
        .collect();
    let is = |expected: &[(&str, &str)]| {
        shape.len() == expected.len()
            && shape
                .iter()
                .zip(expected)
                .all(|((name, title), (want_name, want_title))| {
                    name == want_name && *title == Some(*want_title)
                })
    };
    if is(&[("position", "Vector3"), ("orientation", "Quaternion")]) {
        Some(crate::standard::Pose::TYPE)
    } else if is(&[("linear", "Vector3"), ("angular", "Vector3")]) {
        Some(crate::standard::Twist::TYPE)
    } else if is(&[("force", "Vector3"), ("torque", "Vector3")]) {
        Some(crate::standard::Wrench::TYPE)
    } else {
        None
    }
}

/// `package/msg/Name` as a definition spells a nested type: `package/Name`.
pub(crate) fn short_name(full: &str) -> String {
    full.replacen("/msg/", "/", 1)
}

/// The ROS 2 type of one field, as its definition line spells it.
fn field_type(field: &Field) -> String {
    match field.shape {
        Shape::U32 => "uint32".into(),
        Shape::U64 => "uint64".into(),
        Shape::F64 => "float64".into(),
        Shape::Components(c) => match c.title {
            "Vector3" | "Quaternion" => format!("geometry_msgs/{}", c.title),
            _ => format!("float64[{}]", c.names.len()),
        },
        Shape::Text { .. } => "string".into(),
        Shape::Part(record) => short_name(&type_name(record)),
        Shape::Parts {
            record,
            capacity,
            counted_by,
        } => {
            let item = short_name(&type_name(record));
            match counted_by {
                // At most `capacity` valid entries: a bounded sequence.
                Some(_) => format!("{item}[<={capacity}]"),
                None => format!("{item}[{capacity}]"),
            }
        }
    }
}

/// A readable name as a constant's name: upper case, words joined by `_`.
fn constant_name(prefix: &str, name: &str) -> String {
    let mut out = prefix.to_ascii_uppercase();
    for word in name.split(|c: char| !c.is_ascii_alphanumeric()) {
        if !word.is_empty() {
            out.push('_');
            out.push_str(&word.to_ascii_uppercase());
        }
    }
    out
}

/// The `.msg` definition of `record`: its meaning as a comment, the header if `stamped`, then
/// each recorded field with its meaning and, for codes and status bits, their constants.
pub fn definition(record: &Record, stamped: bool) -> String {
    let mut text = String::new();
    if !record.about.is_empty() {
        text.push_str(&format!("# {}.\n", record.about));
    }
    text.push_str(&format!(
        "# Generated from the stack's description of {}: do not edit.\n",
        record.name
    ));
    if stamped {
        text.push_str("\nstd_msgs/Header header\n");
    }
    // A blank line sets off each field that comes with constants.
    let mut grouped = true;
    for field in record.fields.iter().filter(|f| f.role.recorded()) {
        let constants = matches!(field.role, Role::Code(_) | Role::Flags(_) | Role::SeqOrNone);
        if constants || grouped {
            text.push('\n');
        }
        grouped = constants;
        match field.role {
            Role::Code(code) => {
                for (value, name) in code.known() {
                    text.push_str(&format!(
                        "uint32 {}={value}\n",
                        constant_name(field.name, name)
                    ));
                }
            }
            Role::Flags(flags) => {
                for flag in flags.bits {
                    text.push_str(&format!(
                        "uint32 {}={}  # {}\n",
                        constant_name(field.name, flag.name),
                        flag.bit,
                        flag.about
                    ));
                }
            }
            Role::SeqOrNone => {
                text.push_str(&format!(
                    "uint64 {}=18446744073709551615  # none\n",
                    constant_name(field.name, "none")
                ));
            }
            Role::Plain | Role::Local | Role::Padding => {}
        }
        let mut about = field.about.to_string();
        if !field.unit.is_empty() {
            about.push_str(&format!(", {}", field.unit));
        }
        text.push_str(&format!("{} {}", field_type(field), field.name));
        if !about.is_empty() {
            text.push_str(&format!("  # {about}"));
        }
        text.push('\n');
    }
    text
}

/// The parts `record` nests that are messages of their own (not standard ones), depth first.
pub fn own_parts(record: &'static Record, out: &mut Vec<&'static Record>) {
    for field in record.fields.iter().filter(|f| f.role.recorded()) {
        let nested = match field.shape {
            Shape::Part(r) | Shape::Parts { record: r, .. } => r,
            _ => continue,
        };
        if standard_equivalent(nested).is_none() && !out.iter().any(|r| r.name == nested.name) {
            own_parts(nested, out);
            out.push(nested);
        }
    }
}
