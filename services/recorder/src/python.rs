//! The Python form of the messages: `ctypes` structures for iceoryx2's Python package, with
//! the topics and the limits of their services, written to `python/pushstack/_layouts.py`.
//!
//! Walked from the messages' one description like every other form, so that a field added to
//! a message reaches Python too. A test compares the file in the repository with this walk
//! (and writes it anew when `PUSHSTACK_WRITE_PYTHON=1`), so the two cannot drift apart.

use std::fmt::Write;

use runtime::ipc::{
    TopicKind, MAX_BUFFER, MAX_NODES, MAX_NOTIFIERS, MAX_PUBLISHERS, MAX_SUBSCRIBERS,
};
use shared_types::describe::{Field, Record, Role, Shape};
use shared_types::LAYOUT_VERSION;

use crate::channel::Channel;
use crate::out::TOPIC_PREFIX;

/// The `ctypes` type of a field.
fn ctype(field: &Field) -> String {
    match field.shape {
        Shape::U32 => "ctypes.c_uint32".to_string(),
        Shape::U64 => "ctypes.c_uint64".to_string(),
        Shape::F64 => "ctypes.c_double".to_string(),
        Shape::Components(c) => format!("ctypes.c_double * {}", c.names.len()),
        Shape::Text { capacity } => format!("ctypes.c_uint8 * {capacity}"),
        Shape::Part(record) => record.name.to_string(),
        Shape::Parts {
            record, capacity, ..
        } => format!("{} * {capacity}", record.name),
    }
}

/// `record` and the parts it is made of, parts first, each once.
fn with_parts(record: &'static Record, into: &mut Vec<&'static Record>) {
    for field in record.fields {
        if let Shape::Part(part) | Shape::Parts { record: part, .. } = field.shape {
            with_parts(part, into);
        }
    }
    if !into.iter().any(|r| std::ptr::eq(*r, record)) {
        into.push(record);
    }
}

fn python_str(text: &str) -> String {
    format!("{text:?}")
}

fn class(out: &mut String, record: &Record, type_name: Option<&str>) {
    let _ = writeln!(out, "\n\nclass {}(ctypes.Structure):", record.name);
    if !record.about.is_empty() {
        let _ = writeln!(out, "    \"\"\"{}.\"\"\"\n", record.about);
    }
    let _ = writeln!(out, "    _fields_ = [");
    for field in record.fields {
        let _ = writeln!(
            out,
            "        ({}, {}),",
            python_str(field.name),
            ctype(field)
        );
    }
    let _ = writeln!(out, "    ]");
    let _ = writeln!(out, "    SIZE = {}", record.size);
    let components: Vec<String> = record
        .fields
        .iter()
        .filter_map(|f| match f.shape {
            Shape::Components(c) => Some(format!(
                "{}: ({},)",
                python_str(f.name),
                c.names
                    .iter()
                    .map(|n| python_str(n))
                    .collect::<Vec<_>>()
                    .join(", ")
            )),
            _ => None,
        })
        .collect();
    let _ = writeln!(out, "    COMPONENTS = {{{}}}", components.join(", "));
    let unrecorded: Vec<String> = record
        .fields
        .iter()
        .filter(|f| !f.role.recorded())
        .map(|f| format!("{},", python_str(f.name)))
        .collect();
    let _ = writeln!(out, "    UNRECORDED = ({})", unrecorded.join(" "));
    let none: Vec<String> = record
        .fields
        .iter()
        .filter(|f| matches!(f.role, Role::SeqOrNone))
        .map(|f| format!("{},", python_str(f.name)))
        .collect();
    let _ = writeln!(out, "    SEQ_OR_NONE = ({})", none.join(" "));
    let counted: Vec<String> = record
        .fields
        .iter()
        .filter_map(|f| match f.shape {
            Shape::Parts {
                counted_by: Some(count),
                ..
            } => Some(format!("{}: {}", python_str(f.name), python_str(count))),
            _ => None,
        })
        .collect();
    let _ = writeln!(out, "    COUNTED = {{{}}}", counted.join(", "));
    if let Some(name) = type_name {
        let _ = writeln!(out, "    TYPE_NAME = {}", python_str(name));
        let _ = writeln!(out, "\n    @classmethod");
        let _ = writeln!(out, "    def type_name(cls):");
        let _ = writeln!(
            out,
            "        \"\"\"The iceoryx2 type name, as the stack's Rust processes give it.\"\"\""
        );
        let _ = writeln!(out, "        return cls.TYPE_NAME");
    }
}

fn kind_name(kind: TopicKind) -> &'static str {
    match kind {
        TopicKind::Cyclic => "cyclic",
        TopicKind::Ordered => "ordered",
    }
}

/// The text of `python/pushstack/_layouts.py`.
pub fn python_layouts() -> String {
    let mut out = String::from(
        "\"\"\"The stack's messages as ctypes structures, its topics and their limits.\n\
         \n\
         Generated from the messages' one description (shared-types) by the recorder's\n\
         `python_layouts` test: `PUSHSTACK_WRITE_PYTHON=1 cargo test -p recorder python_layouts`\n\
         writes it, and the same test fails while it differs. Do not edit.\n\
         \"\"\"\n\
         \n\
         import ctypes\n\
         from collections import namedtuple\n",
    );
    let _ = writeln!(out, "\nLAYOUT_VERSION = {LAYOUT_VERSION}");
    let mut records = Vec::new();
    for channel in Channel::ALL {
        with_parts(channel.record(), &mut records);
    }
    for record in &records {
        let type_name = Channel::ALL
            .into_iter()
            .find(|c| std::ptr::eq(c.record(), *record))
            .map(Channel::schema_name);
        class(&mut out, record, type_name);
    }
    let _ = writeln!(
        out,
        "\n\nTopic = namedtuple(\"Topic\", \"message kind history buffer\")\n\
         \"\"\"One topic: its message, `cyclic` (only the newest sample matters) or `ordered`\n\
         (none may be lost), the samples a late subscriber still receives, and the buffer of an\n\
         ordinary subscriber.\"\"\"\n\
         \n\
         TOPICS = {{"
    );
    for channel in Channel::ALL {
        let kind = channel.kind();
        let _ = writeln!(
            out,
            "    {}: Topic({}, {}, {}, {}),",
            python_str(channel.leaf()),
            channel.record().name,
            python_str(kind_name(kind)),
            kind.history(),
            kind.buffer()
        );
    }
    let _ = writeln!(out, "}}");
    let _ = writeln!(
        out,
        "\n# The iceoryx2 services: `pushstack/<instance>/<topic>` carries the messages and\n\
         # `pushstack/<instance>/<topic>/event` wakes the subscribers.\n\
         SERVICE_ROOT = \"pushstack\"\n\
         EVENT_SUFFIX = \"/event\"\n\
         # The topics' names in recordings and in the live view.\n\
         RECORDED_PREFIX = {}\n\
         # Limits each topic was created with: a subscriber may ask for at most MAX_BUFFER\n\
         # samples, and each topic admits MAX_SUBSCRIBERS subscribers (and as many listeners on\n\
         # its event service), the stack's own included.\n\
         MAX_BUFFER = {MAX_BUFFER}\n\
         MAX_PUBLISHERS = {MAX_PUBLISHERS}\n\
         MAX_SUBSCRIBERS = {MAX_SUBSCRIBERS}\n\
         MAX_LISTENERS = {MAX_SUBSCRIBERS}\n\
         MAX_NOTIFIERS = {MAX_NOTIFIERS}\n\
         MAX_NODES = {MAX_NODES}",
        python_str(TOPIC_PREFIX)
    );
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn python_layouts() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../python/pushstack/_layouts.py");
        let text = super::python_layouts();
        if std::env::var_os("PUSHSTACK_WRITE_PYTHON").is_some() {
            std::fs::write(&path, &text).unwrap();
        }
        let written = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            written == text,
            "{} is not the messages' Python form: run \
             `PUSHSTACK_WRITE_PYTHON=1 cargo test -p recorder python_layouts`",
            path.display()
        );
    }

    #[test]
    fn parts_come_before_the_messages_that_hold_them() {
        let text = super::python_layouts();
        let at = |name: &str| text.find(&format!("class {name}(")).unwrap();
        assert!(at("Pose") < at("RobotState"));
        assert!(at("ProtectiveStop") < at("RobotState"));
        assert_eq!(text.matches("class Pose(").count(), 1);
        assert!(text.contains(&format!(
            "TYPE_NAME = \"pushstack.RobotState.v{}\"",
            shared_types::messages::LAYOUT_VERSION
        )));
    }
}
