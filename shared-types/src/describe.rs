//! The one description of every message, from which each of its other forms is derived.
//!
//! A message struct derives [`Described`]; the struct *is* the description, with
//! `#[describe(...)]` on its fields for what the type alone does not say. The derive produces
//! a static [`Record`] (each field's name, meaning, unit, byte offset and size, [`Shape`] and
//! [`Role`]) and visitors ([`Fields::visit`], [`Fields::visit_mut`]) that hand every field's
//! value to a form. The JSON form and its JSON Schema (the recorder), the CSV columns (the
//! recorder's export) and the trace columns (the plant) all walk these, so a field added to a
//! struct reaches every form without another edit, and a form cannot forget one.
//!
//! Why a description of our own rather than serde and schemars: the forms disagree with the
//! plain struct in ways that are facts about the fields, not about one format. A code travels
//! with its readable name, status bits as booleans, `u64::MAX` as "none", a counted array as
//! its valid entries only, bench stamps not at all; the schema must stay free of `$ref` and of
//! type unions (Foxglove's schema reader refuses both); the CSV and the trace are flat columns
//! named by path. Serde's data model has no place for units, meanings or these roles, and a
//! derived `Serialize` would fit one format only, where the CDR form to come must write the
//! very same fields in declaration order with the `repr(C)` sizes. The [`Record`] carries all
//! of that as data: a new form (CDR, a ROS 2 `.msg` file, Foxglove's schemas) is one more walk.
//!
//! Attributes on a field (all optional):
//! - `about = "..."`: what it means, with its unit where it is a scalar (the schema's text).
//! - `unit = "..."`: the unit of each component of a number array.
//! - `axes = VECTOR3` / `QUATERNION` / `JOINTS7`: a `[f64; N]` read as named components
//!   (`{x, y, z}`, `{a1, .., a7}`).
//! - `short = "..."`: the stem of its compact column name (default: the field name).
//! - `item = "..."`: what one entry of an array of parts is.
//! - `len = other_field`: an array of parts whose valid length is the `u32` field named.
//! - one role: `code = Frame::CODE` (a `u32` code with names), `flags = status::FLAGS` (named
//!   status bits), `seq_or_none` (a `u64` where `u64::MAX` means none), `local` (meaningful on
//!   this machine only: recordings leave it out), `padding` (keeps the layout explicit).
//!
//! On the struct: `about = "..."`, what the message is.

pub use shared_types_derive::Described;

/// A type whose fields are described: every message and every part of one.
pub trait Described: Fields + Default {
    /// The description.
    const RECORD: &'static Record;
}

/// The value side of a description, usable behind `dyn` (nested parts, arrays of parts).
pub trait Fields {
    /// The description of this value's type.
    fn record(&self) -> &'static Record;
    /// Hand every field to `f`, in declaration order.
    fn visit(&self, f: &mut dyn FnMut(&'static Field, Value<'_>));
    /// Hand every field to `f` for writing, in declaration order.
    fn visit_mut(&mut self, f: &mut dyn FnMut(&'static Field, ValueMut<'_>));
}

/// The static description of one message or part.
#[derive(Debug)]
pub struct Record {
    /// The Rust type name (`"Pose"`).
    pub name: &'static str,
    /// What the message is (empty for parts).
    pub about: &'static str,
    /// Size in bytes of the `repr(C)` layout.
    pub size: usize,
    /// Every field, in declaration (and memory) order.
    pub fields: &'static [Field],
}

/// The static description of one field.
#[derive(Debug)]
pub struct Field {
    /// The Rust field name; also its JSON key and path segment.
    pub name: &'static str,
    /// What it means, with its unit where it is a scalar.
    pub about: &'static str,
    /// The unit of each component of a number array (empty otherwise).
    pub unit: &'static str,
    /// The stem of its compact column name.
    pub short: &'static str,
    /// What one entry of an array of parts is (empty otherwise).
    pub item: &'static str,
    /// Byte offset in the `repr(C)` layout.
    pub offset: usize,
    /// Size in bytes.
    pub size: usize,
    /// What the value is made of.
    pub shape: Shape,
    /// What the value means beyond its type.
    pub role: Role,
}

/// What a field's value is made of.
#[derive(Debug, Clone, Copy)]
pub enum Shape {
    /// `u32`.
    U32,
    /// `u64`.
    U64,
    /// `f64`.
    F64,
    /// `[f64; N]` with named components.
    Components(&'static Components),
    /// `[u8; N]`: UTF-8 text, NUL-padded.
    Text {
        /// N.
        capacity: usize,
    },
    /// A nested described struct.
    Part(&'static Record),
    /// `[T; N]` of a described struct.
    Parts {
        /// T's description.
        record: &'static Record,
        /// N.
        capacity: usize,
        /// The `u32` field that says how many entries are valid (all of them if `None`).
        counted_by: Option<&'static str>,
    },
}

impl Shape {
    /// An array of parts whose valid length is the field `counted_by`. Used by the derive in
    /// a constant, so that `len` on anything else fails to compile.
    pub const fn counted(shape: Shape, counted_by: &'static str) -> Shape {
        match shape {
            Shape::Parts {
                record, capacity, ..
            } => Shape::Parts {
                record,
                capacity,
                counted_by: Some(counted_by),
            },
            _ => panic!("`len` is for arrays of described parts"),
        }
    }
}

/// The names of a number array's components.
#[derive(Debug)]
pub struct Components {
    /// The conventional type name of the group (`"Vector3"`), as viewers know it.
    pub title: &'static str,
    /// One name per component, in order.
    pub names: &'static [&'static str],
}

/// A 3-vector `{x, y, z}`.
pub const VECTOR3: Components = Components {
    title: "Vector3",
    names: &["x", "y", "z"],
};

/// A quaternion `{x, y, z, w}`.
pub const QUATERNION: Components = Components {
    title: "Quaternion",
    names: &["x", "y", "z", "w"],
};

/// One value per joint of a 7-axis arm `{a1, .., a7}`, in chain order from the base, as the
/// FRI joint arrays hold them. The names are KUKA's axis names A1 to A7 (the LWR 4+'s KRL
/// counts the redundant third joint as E1 and the ones after it as A3 to A6).
pub const JOINTS7: Components = Components {
    title: "Joints7",
    names: &["a1", "a2", "a3", "a4", "a5", "a6", "a7"],
};

/// What a field's value means beyond its type.
#[derive(Debug, Clone, Copy)]
pub enum Role {
    /// Nothing more.
    Plain,
    /// A `u32` code with readable names.
    Code(&'static Code),
    /// A `u32` word of status bits, some of them named.
    Flags(&'static Flags),
    /// A `u64` sequence number where `u64::MAX` means none.
    SeqOrNone,
    /// Meaningful on this machine only (a `CLOCK_MONOTONIC` stamp): recordings leave it out,
    /// which also keeps lockstep recordings repeatable.
    Local,
    /// Keeps the layout explicit; carries nothing.
    Padding,
}

impl Role {
    /// Whether recordings, exports and traces carry the field.
    pub fn recorded(self) -> bool {
        !matches!(self, Role::Local | Role::Padding)
    }
}

/// Readable names of a `u32` code.
#[derive(Debug)]
pub struct Code {
    /// What the readable name says, for the schema (`"world, tool or unknown"`).
    pub name_about: &'static str,
    /// The name of a code, `None` for an unknown one.
    pub name: fn(u32) -> Option<&'static str>,
    /// Whether tables (the CSV export) carry the name beside the code.
    pub in_tables: bool,
}

impl Code {
    /// The name of `code`, or `"unknown"`.
    pub fn name_of(&self, code: u32) -> &'static str {
        (self.name)(code).unwrap_or("unknown")
    }

    /// Every known code with its name, in ascending order. Codes are small: the search stops
    /// at 64.
    pub fn known(&self) -> impl Iterator<Item = (u32, &'static str)> + '_ {
        (0..64).filter_map(|code| Some((code, (self.name)(code)?)))
    }
}

/// Named bits of a `u32` status word.
#[derive(Debug)]
pub struct Flags {
    /// Where the named bits go beside the word: `Some` groups them in one object, `None` puts
    /// each beside the word.
    pub group: Option<FlagGroup>,
    /// The named bits.
    pub bits: &'static [Flag],
}

/// A group of named bits.
#[derive(Debug)]
pub struct FlagGroup {
    /// Its field name (`"status_flags"`).
    pub name: &'static str,
    /// Its type name (`"StatusFlags"`).
    pub title: &'static str,
    /// What it is.
    pub about: &'static str,
}

/// One named bit.
#[derive(Debug)]
pub struct Flag {
    /// Its field name.
    pub name: &'static str,
    /// The bit's mask.
    pub bit: u32,
    /// What it says when set.
    pub about: &'static str,
}

/// One field's value, for reading.
#[derive(Clone, Copy)]
pub enum Value<'a> {
    /// A `u32`.
    U32(u32),
    /// A `u64`.
    U64(u64),
    /// An `f64`.
    F64(f64),
    /// The components of a number array.
    Components(&'a [f64]),
    /// NUL-padded text.
    Text(&'a [u8]),
    /// A nested part.
    Part(&'a dyn Fields),
    /// An array of parts and how many of its entries are valid.
    Parts(&'a dyn Items, usize),
}

/// One field, for writing.
pub enum ValueMut<'a> {
    /// A `u32`.
    U32(&'a mut u32),
    /// A `u64`.
    U64(&'a mut u64),
    /// An `f64`.
    F64(&'a mut f64),
    /// The components of a number array.
    Components(&'a mut [f64]),
    /// NUL-padded text.
    Text(&'a mut [u8]),
    /// A nested part.
    Part(&'a mut dyn Fields),
    /// An array of parts, and the count of valid entries if it has one.
    Parts(&'a mut dyn Items, Option<&'a mut u32>),
}

/// An array of described parts.
pub trait Items {
    /// How many entries it holds.
    fn capacity(&self) -> usize;
    /// Entry `index`.
    fn item(&self, index: usize) -> Option<&dyn Fields>;
    /// Entry `index`, for writing.
    fn item_mut(&mut self, index: usize) -> Option<&mut dyn Fields>;
}

impl<T: Fields, const N: usize> Items for [T; N] {
    fn capacity(&self) -> usize {
        N
    }
    fn item(&self, index: usize) -> Option<&dyn Fields> {
        self.get(index).map(|item| item as &dyn Fields)
    }
    fn item_mut(&mut self, index: usize) -> Option<&mut dyn Fields> {
        self.get_mut(index).map(|item| item as &mut dyn Fields)
    }
}

/// A type a described field may have. Used by the derive.
#[diagnostic::on_unimplemented(
    message = "`{Self}` cannot be a field of a described message",
    note = "fields are u32, u64, f64, [u8; N] (text), a Described struct or an array of one; \
            a [f64; N] needs #[describe(axes = ...)]"
)]
pub trait FieldType {
    /// What the type is made of.
    const SHAPE: Shape;
    /// The value, for reading.
    fn value(&self) -> Value<'_>;
    /// The value, for writing.
    fn value_mut(&mut self) -> ValueMut<'_>;
}

impl FieldType for u32 {
    const SHAPE: Shape = Shape::U32;
    fn value(&self) -> Value<'_> {
        Value::U32(*self)
    }
    fn value_mut(&mut self) -> ValueMut<'_> {
        ValueMut::U32(self)
    }
}

impl FieldType for u64 {
    const SHAPE: Shape = Shape::U64;
    fn value(&self) -> Value<'_> {
        Value::U64(*self)
    }
    fn value_mut(&mut self) -> ValueMut<'_> {
        ValueMut::U64(self)
    }
}

impl FieldType for f64 {
    const SHAPE: Shape = Shape::F64;
    fn value(&self) -> Value<'_> {
        Value::F64(*self)
    }
    fn value_mut(&mut self) -> ValueMut<'_> {
        ValueMut::F64(self)
    }
}

impl<const N: usize> FieldType for [u8; N] {
    const SHAPE: Shape = Shape::Text { capacity: N };
    fn value(&self) -> Value<'_> {
        Value::Text(self)
    }
    fn value_mut(&mut self) -> ValueMut<'_> {
        ValueMut::Text(self)
    }
}

impl<T: Described> FieldType for T {
    const SHAPE: Shape = Shape::Part(T::RECORD);
    fn value(&self) -> Value<'_> {
        Value::Part(self)
    }
    fn value_mut(&mut self) -> ValueMut<'_> {
        ValueMut::Part(self)
    }
}

impl<T: Described, const N: usize> FieldType for [T; N] {
    const SHAPE: Shape = Shape::Parts {
        record: T::RECORD,
        capacity: N,
        counted_by: None,
    };
    fn value(&self) -> Value<'_> {
        Value::Parts(self, N)
    }
    fn value_mut(&mut self) -> ValueMut<'_> {
        ValueMut::Parts(self, None)
    }
}

/// NUL-padded text up to its first NUL (empty if it is not UTF-8).
pub fn text(bytes: &[u8]) -> &str {
    let end = bytes.iter().position(|b| *b == 0).unwrap_or(bytes.len());
    std::str::from_utf8(&bytes[..end]).unwrap_or("")
}

/// Store `value` NUL-padded, cut to the buffer at a character boundary.
pub fn set_text(bytes: &mut [u8], value: &str) {
    bytes.fill(0);
    let mut end = value.len().min(bytes.len());
    while !value.is_char_boundary(end) {
        end -= 1;
    }
    bytes[..end].copy_from_slice(&value.as_bytes()[..end]);
}

/// One step on the way from a message to one of its leaves.
#[derive(Debug, Clone, Copy)]
pub enum Step {
    /// Into a field.
    Field(&'static Field),
    /// Into entry `i` of an array of parts.
    Item(usize),
    /// Into a named component of a number array.
    Component(&'static str),
}

/// A path of steps, named the way a form names it.
#[derive(Debug, Clone, Copy)]
pub struct Path<'a>(pub &'a [Step]);

impl Path<'_> {
    /// Segments joined with dots: `tcp_pose.position.x`, `poses.3.orientation.w`. The JSON
    /// form's path, and the CSV export's column names.
    pub fn dotted(&self) -> String {
        let mut out = String::new();
        for (i, step) in self.0.iter().enumerate() {
            if i > 0 {
                out.push('.');
            }
            match step {
                Step::Field(field) => out.push_str(field.name),
                Step::Item(index) => out.push_str(&index.to_string()),
                Step::Component(name) => out.push_str(name),
            }
        }
        out
    }

    /// The fields' short stems and the component names run together: `cmd_vx`, `fz`. The
    /// trace's column names.
    pub fn compact(&self) -> String {
        let mut out = String::new();
        for step in self.0 {
            match step {
                Step::Field(field) => out.push_str(field.short),
                Step::Item(index) => out.push_str(&index.to_string()),
                Step::Component(name) => out.push_str(name),
            }
        }
        out
    }
}

/// One leaf value: a scalar, a component, or text.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Leaf<'a> {
    /// A `u32`.
    U32(u32),
    /// A `u64`.
    U64(u64),
    /// An `f64` or a component.
    F64(f64),
    /// Text.
    Text(&'a str),
    /// An entry of a counted array past its valid ones, in a table padded to a common width.
    Blank,
}

/// How many entries of a counted array of parts a leaf walk visits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Entries {
    /// The valid ones only.
    Valid,
    /// Exactly this many (capped at the capacity), the ones past the valid count as blanks:
    /// rows of one table then have the same columns.
    Padded(usize),
}

/// Hand every recorded leaf of `value` to `f` with its path and field, in declaration order.
/// Fields whose [`Role`] is not recorded are skipped, and so are their parts.
pub fn leaves(value: &dyn Fields, entries: Entries, f: &mut dyn FnMut(Path<'_>, &Field, Leaf<'_>)) {
    let mut path = Vec::new();
    walk(value, entries, &mut path, f);
}

fn walk(
    value: &dyn Fields,
    entries: Entries,
    path: &mut Vec<Step>,
    f: &mut dyn FnMut(Path<'_>, &Field, Leaf<'_>),
) {
    value.visit(&mut |field, value| {
        if !field.role.recorded() {
            return;
        }
        path.push(Step::Field(field));
        match value {
            Value::U32(v) => f(Path(path), field, Leaf::U32(v)),
            Value::U64(v) => f(Path(path), field, Leaf::U64(v)),
            Value::F64(v) => f(Path(path), field, Leaf::F64(v)),
            Value::Text(bytes) => f(Path(path), field, Leaf::Text(text(bytes))),
            Value::Components(values) => {
                for (name, v) in component_names(field).iter().zip(values) {
                    path.push(Step::Component(name));
                    f(Path(path), field, Leaf::F64(*v));
                    path.pop();
                }
            }
            Value::Part(part) => walk(part, entries, path, f),
            Value::Parts(items, valid) => {
                for index in 0..entry_count(field, items.capacity(), valid, entries) {
                    path.push(Step::Item(index));
                    match items.item(index).filter(|_| index < valid) {
                        Some(item) => walk(item, entries, path, f),
                        None => blanks(item_record(field), entries, path, f),
                    }
                    path.pop();
                }
            }
        }
        path.pop();
    });
}

/// The leaves of a part that is not there: every one blank.
fn blanks(
    record: Option<&'static Record>,
    entries: Entries,
    path: &mut Vec<Step>,
    f: &mut dyn FnMut(Path<'_>, &Field, Leaf<'_>),
) {
    for field in record.map_or(&[][..], |r| r.fields) {
        if !field.role.recorded() {
            continue;
        }
        path.push(Step::Field(field));
        match field.shape {
            Shape::U32 | Shape::U64 | Shape::F64 | Shape::Text { .. } => {
                f(Path(path), field, Leaf::Blank)
            }
            Shape::Components(components) => {
                for name in components.names {
                    path.push(Step::Component(name));
                    f(Path(path), field, Leaf::Blank);
                    path.pop();
                }
            }
            Shape::Part(record) => blanks(Some(record), entries, path, f),
            Shape::Parts {
                record, capacity, ..
            } => {
                for index in 0..entry_count(field, capacity, 0, entries) {
                    path.push(Step::Item(index));
                    blanks(Some(record), entries, path, f);
                    path.pop();
                }
            }
        }
        path.pop();
    }
}

fn component_names(field: &Field) -> &'static [&'static str] {
    match field.shape {
        Shape::Components(components) => components.names,
        _ => &[],
    }
}

fn item_record(field: &Field) -> Option<&'static Record> {
    match field.shape {
        Shape::Parts { record, .. } => Some(record),
        _ => None,
    }
}

/// How many entries of an array a walk visits: all of an uncounted one, and of a counted one
/// the valid entries or the padded width.
fn entry_count(field: &Field, capacity: usize, valid: usize, entries: Entries) -> usize {
    let counted = matches!(
        field.shape,
        Shape::Parts {
            counted_by: Some(_),
            ..
        }
    );
    match (counted, entries) {
        (false, _) => capacity,
        (true, Entries::Valid) => valid.min(capacity),
        (true, Entries::Padded(width)) => width.min(capacity),
    }
}

/// The most valid entries any counted array of `value` has: the width that fits every row of
/// a table of such values.
pub fn widest(value: &dyn Fields) -> usize {
    let mut most = 0;
    value.visit(&mut |field, value| match value {
        Value::Parts(items, valid) if field.role.recorded() => {
            if matches!(
                field.shape,
                Shape::Parts {
                    counted_by: Some(_),
                    ..
                }
            ) {
                most = most.max(valid);
            }
            for item in (0..valid).filter_map(|i| items.item(i)) {
                most = most.max(widest(item));
            }
        }
        Value::Part(part) if field.role.recorded() => most = most.max(widest(part)),
        _ => {}
    });
    most
}

#[cfg(test)]
mod tests {
    use super::*;

    const PROBE_CODE: Code = Code {
        name_about: "a or b",
        name: |code| ["a", "b"].get(code as usize).copied(),
        in_tables: true,
    };

    const PROBE_FLAGS: Flags = Flags {
        group: None,
        bits: &[Flag {
            name: "low",
            bit: 1,
            about: "The low bit",
        }],
    };

    #[derive(Debug, Clone, Copy, Default, PartialEq, Described)]
    struct Inner {
        #[describe(about = "A number", short = "n")]
        number: f64,
        #[describe(about = "A vector", unit = "m", axes = VECTOR3, short = "v")]
        vector: [f64; 3],
    }

    #[derive(Debug, Clone, Copy, Default, PartialEq, Described)]
    #[describe(about = "Every shape and role")]
    struct Probe {
        #[describe(about = "A code", code = PROBE_CODE)]
        code: u32,
        #[describe(about = "Bits", flags = PROBE_FLAGS)]
        bits: u32,
        #[describe(about = "A sequence", seq_or_none)]
        seq: u64,
        #[describe(local)]
        stamp: u64,
        #[describe(about = "Text")]
        text: [u8; 8],
        #[describe(about = "A part", short = "p_")]
        part: Inner,
        #[describe(about = "Valid entries")]
        count: u32,
        #[describe(padding)]
        reserved: u32,
        #[describe(about = "Counted parts", item = "One part", len = count)]
        items: [Inner; 3],
    }

    fn probe() -> Probe {
        let mut probe = Probe {
            code: 1,
            bits: 1,
            seq: u64::MAX,
            stamp: 5,
            count: 1,
            ..Default::default()
        };
        set_text(&mut probe.text, "hi");
        probe.part.vector = [1.0, 2.0, 3.0];
        probe.items[0].number = 7.0;
        probe.items[1].number = 8.0;
        probe
    }

    fn names(probe: &Probe, entries: Entries, compact: bool) -> Vec<String> {
        let mut names = Vec::new();
        leaves(probe, entries, &mut |path, _, _| {
            names.push(if compact {
                path.compact()
            } else {
                path.dotted()
            })
        });
        names
    }

    #[test]
    fn the_record_follows_the_struct() {
        let record = Probe::RECORD;
        assert_eq!(record.name, "Probe");
        assert_eq!(record.about, "Every shape and role");
        assert_eq!(record.size, std::mem::size_of::<Probe>());
        let names: Vec<_> = record.fields.iter().map(|f| f.name).collect();
        assert_eq!(
            names,
            ["code", "bits", "seq", "stamp", "text", "part", "count", "reserved", "items"]
        );
        let items = &record.fields[8];
        assert_eq!(items.offset, std::mem::offset_of!(Probe, items));
        assert!(matches!(
            items.shape,
            Shape::Parts {
                capacity: 3,
                counted_by: Some("count"),
                ..
            }
        ));
        assert!(matches!(record.fields[0].role, Role::Code(_)));
        assert!(!record.fields[3].role.recorded());
        assert!(!record.fields[7].role.recorded());
    }

    #[test]
    fn leaves_are_the_recorded_scalars_by_path() {
        let probe = probe();
        assert_eq!(
            names(&probe, Entries::Valid, false),
            [
                "code",
                "bits",
                "seq",
                "text",
                "part.number",
                "part.vector.x",
                "part.vector.y",
                "part.vector.z",
                "count",
                "items.0.number",
                "items.0.vector.x",
                "items.0.vector.y",
                "items.0.vector.z",
            ]
        );
        assert_eq!(
            names(&probe, Entries::Valid, true)[4..8],
            ["p_n", "p_vx", "p_vy", "p_vz"]
        );
        let mut values = Vec::new();
        leaves(&probe, Entries::Valid, &mut |_, _, leaf| {
            if let Leaf::Text(text) = leaf {
                values.push(text.to_string());
            }
            if let Leaf::F64(v) = leaf {
                values.push(v.to_string());
            }
        });
        assert_eq!(values, ["hi", "0", "1", "2", "3", "7", "0", "0", "0"]);
    }

    #[test]
    fn a_padded_walk_gives_every_row_the_same_columns() {
        let one = probe();
        let none = Probe::default();
        let width = widest(&one);
        assert_eq!(width, 1);
        assert_eq!(widest(&none), 0);
        let padded = |p: &Probe| names(p, Entries::Padded(2), false);
        assert_eq!(padded(&one), padded(&none));
        assert_eq!(
            padded(&one).len(),
            names(&one, Entries::Valid, false).len() + 4
        );
        let mut blanks = 0;
        leaves(&one, Entries::Padded(2), &mut |_, _, leaf| {
            blanks += usize::from(leaf == Leaf::Blank);
        });
        // The second entry is past the count: its four leaves are blank, though it holds 8.
        assert_eq!(blanks, 4);
    }

    #[test]
    fn a_count_beyond_the_capacity_is_cut() {
        let probe = Probe {
            count: 99,
            ..Default::default()
        };
        assert_eq!(widest(&probe), 3);
        assert_eq!(names(&probe, Entries::Valid, false).len(), 9 + 3 * 4);
    }

    #[test]
    fn visit_mut_reaches_every_field() {
        let mut probe = Probe::default();
        let mut next = 0.0;
        fn fill(fields: &mut dyn Fields, next: &mut f64) {
            fields.visit_mut(&mut |_, value| {
                *next += 1.0;
                match value {
                    ValueMut::U32(v) => *v = *next as u32,
                    ValueMut::U64(v) => *v = *next as u64,
                    ValueMut::F64(v) => *v = *next,
                    ValueMut::Components(vs) => vs.iter_mut().for_each(|v| *v = *next),
                    ValueMut::Text(bytes) => set_text(bytes, "set"),
                    ValueMut::Part(part) => fill(part, next),
                    ValueMut::Parts(items, count) => {
                        for i in 0..items.capacity() {
                            fill(items.item_mut(i).unwrap(), next);
                        }
                        if let Some(count) = count {
                            *count = 2;
                        }
                    }
                }
            });
        }
        fill(&mut probe, &mut next);
        assert_eq!(probe.code, 1);
        assert_eq!(probe.stamp, 4);
        assert_eq!(text(&probe.text), "set");
        assert_eq!(probe.part.vector, [8.0; 3]);
        assert_eq!(probe.count, 2);
        assert_eq!(probe.items[2].vector, [17.0; 3]);
    }

    #[test]
    fn codes_name_the_known_ones() {
        assert_eq!(PROBE_CODE.name_of(1), "b");
        assert_eq!(PROBE_CODE.name_of(2), "unknown");
        assert_eq!(PROBE_CODE.known().collect::<Vec<_>>(), [(0, "a"), (1, "b")]);
    }

    #[test]
    fn text_is_cut_at_a_character_boundary() {
        let mut bytes = [0u8; 5];
        set_text(&mut bytes, "ééé");
        assert_eq!(text(&bytes), "éé");
        set_text(&mut bytes, "ab");
        assert_eq!(bytes, [b'a', b'b', 0, 0, 0]);
        assert_eq!(text(&[0xff, 0]), "");
    }
}
