//! CSV export of a run, one file per topic, for spreadsheets and quick scripts.
//!
//! Columns are named like the JSON fields in the recording (`tcp_pose.position.x`), so the
//! same name finds a value in Foxglove and in a spreadsheet. Every file that has a plant time
//! gets a `time_s` column first: the state's stamp, or for a command or a report the stamp of
//! the state it refers to.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use shared_types::describe::{self, Described, Entries, Field, Fields, Leaf, Role};
use shared_types::{
    ActionStatus, JointState, LinkDiagnostics, ObjectPoses, RobotState, TwistCommand,
};

use crate::channel::Channel;
use crate::read::Run;

/// A text cell, quoted when it would otherwise break the row.
fn quote(value: &str) -> String {
    if value.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", value.replace('"', "\"\""))
    } else {
        value.to_string()
    }
}

/// The cell of one leaf: numbers as Rust prints them (shortest round trip), a sequence number
/// that means none blank, text quoted.
fn cell(field: &Field, leaf: Leaf<'_>) -> String {
    match leaf {
        Leaf::U64(u64::MAX) if matches!(field.role, Role::SeqOrNone) => String::new(),
        Leaf::U32(v) => v.to_string(),
        Leaf::U64(v) => v.to_string(),
        Leaf::F64(v) => v.to_string(),
        Leaf::Text(text) => quote(text),
        Leaf::Blank => String::new(),
    }
}

/// Every column of `row` as (name, cell), in order: the leaves of the message (counted arrays
/// padded to `width` entries), with a code's name beside it where tables carry it. Names are
/// made only when asked for.
pub(crate) fn columns(
    row: &dyn Fields,
    width: usize,
    f: &mut dyn FnMut(&dyn Fn() -> String, String),
) {
    describe::leaves(row, Entries::Padded(width), &mut |path, field, leaf| {
        f(&|| path.dotted(), cell(field, leaf));
        if let Role::Code(code) = field.role {
            if code.in_tables {
                let name = match leaf {
                    Leaf::U32(v) => quote(code.name_of(v)),
                    _ => String::new(),
                };
                f(&|| format!("{}_name", path.dotted()), name);
            }
        }
    });
}

/// The plant time of a row, if the table has a `time_s` column.
type Stamp<'a, T> = Option<&'a dyn Fn(&T) -> Option<u64>>;

fn time_cell(stamp_ns: Option<u64>) -> String {
    stamp_ns.map_or_else(String::new, |ns| (ns as f64 * 1e-9).to_string())
}

/// Write `rows` to `path` with a header row (also when there are no rows). Every row has the
/// columns of the widest one.
fn write_table<T: Described>(path: &Path, rows: &[T], stamp: Stamp<'_, T>) -> Result<()> {
    let context = || format!("cannot write {}", path.display());
    let mut out = BufWriter::new(File::create(path).with_context(context)?);
    let width = rows
        .iter()
        .map(|row| describe::widest(row))
        .max()
        .unwrap_or(0);
    let mut header = Vec::new();
    if stamp.is_some() {
        header.push("time_s".to_string());
    }
    columns(&T::default(), width, &mut |name, _| header.push(name()));
    writeln!(out, "{}", header.join(",")).with_context(context)?;
    for row in rows {
        let mut cells = Vec::with_capacity(header.len());
        if let Some(stamp) = stamp {
            cells.push(time_cell(stamp(row)));
        }
        columns(row, width, &mut |_, cell| cells.push(cell));
        writeln!(out, "{}", cells.join(",")).with_context(context)?;
    }
    out.flush().with_context(context)
}

/// Where the CSV export of `channel` of the recording named `stem` goes in `dir`:
/// `<stem>-<topic>.csv`, so that the tables of two recordings in one folder stay apart.
pub fn csv_path(dir: &Path, stem: &str, channel: Channel) -> PathBuf {
    dir.join(format!("{stem}-{}.csv", channel.leaf()))
}

/// Every file [`export_csv`] writes, in [`Channel::ALL`] order.
pub fn csv_paths(dir: &Path, stem: &str) -> Vec<PathBuf> {
    Channel::ALL
        .into_iter()
        .map(|channel| csv_path(dir, stem, channel))
        .collect()
}

/// Write one CSV file per topic of the recording named `stem` into `dir` (created if missing),
/// each with a header row, also for topics with no messages. Returns the files, [`csv_paths`].
pub fn export_csv(run: &Run, dir: &Path, stem: &str) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let mut written = Vec::new();
    for channel in Channel::ALL {
        let file = csv_path(dir, stem, channel);
        // A command or a report is at the time of the state it refers to.
        match channel {
            Channel::RobotState => {
                write_table(&file, &run.states, Some(&|s: &RobotState| Some(s.stamp_ns)))
            }
            Channel::TwistCommand => write_table(
                &file,
                &run.commands,
                Some(&|c: &TwistCommand| run.stamp_of(c.answers_state)),
            ),
            Channel::ActionCommand => write_table(&file, &run.actions, None),
            Channel::ActionStatus => write_table(
                &file,
                &run.statuses,
                Some(&|s: &ActionStatus| run.stamp_of(s.state_seq)),
            ),
            Channel::ObjectPoses => write_table(
                &file,
                &run.object_poses,
                Some(&|o: &ObjectPoses| Some(o.stamp_ns)),
            ),
            Channel::LinkDiagnostics => write_table(
                &file,
                &run.link_diagnostics,
                Some(&|l: &LinkDiagnostics| Some(l.stamp_ns)),
            ),
            Channel::JointState => write_table(
                &file,
                &run.joint_states,
                Some(&|j: &JointState| Some(j.stamp_ns)),
            ),
        }?;
        written.push(file);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_cells_are_quoted_only_when_needed() {
        assert_eq!(quote("support contact"), "support contact");
        assert_eq!(quote("a,b"), "\"a,b\"");
        assert_eq!(quote("say \"hi\""), "\"say \"\"hi\"\"\"");
    }

    fn names<T: Described>(row: &T, width: usize) -> Vec<String> {
        let mut names = Vec::new();
        columns(row, width, &mut |name, _| names.push(name()));
        names
    }

    fn cells<T: Described>(row: &T, width: usize) -> Vec<String> {
        let mut cells = Vec::new();
        columns(row, width, &mut |_, cell| cells.push(cell));
        cells
    }

    #[test]
    fn the_header_names_as_many_cells_as_every_row() {
        let none = RobotState {
            applied_command_seq: u64::MAX,
            ..Default::default()
        };
        let header = names(&RobotState::default(), 0);
        assert_eq!(names(&none, 0), header);
        assert_eq!(cells(&none, 0).len(), header.len());
        assert!(header.contains(&"wrench.torque.z".to_string()));
        let seq = header
            .iter()
            .position(|h| h == "applied_command_seq")
            .unwrap();
        assert_eq!(cells(&none, 0)[seq], "");
        assert!(!header.contains(&"sent_ns".to_string()));
    }

    #[test]
    fn tables_carry_the_names_of_actions_and_end_reasons() {
        let action = shared_types::ActionCommand {
            kind: shared_types::ActionKind::Push as u32,
            ..Default::default()
        };
        let header = names(&action, 0);
        assert_eq!(header[..4], ["seq", "kind", "kind_name", "flags"]);
        assert_eq!(header[4], "params.speed");
        assert_eq!(cells(&action, 0)[2], "push");
        let mut report = ActionStatus {
            reason: shared_types::EndReason::ObjectContact as u32,
            ..Default::default()
        };
        report.set_detail("a, b");
        let header = names(&report, 0);
        assert_eq!(header[4], "reason_name");
        assert!(!header.contains(&"outcome_name".to_string()));
        let row = cells(&report, 0);
        assert_eq!(row[4], "object contact");
        assert_eq!(row.last().unwrap(), "\"a, b\"");
    }

    #[test]
    fn object_columns_are_padded_to_the_widest_row() {
        let two = ObjectPoses {
            count: 2,
            ..Default::default()
        };
        let none = ObjectPoses::default();
        assert_eq!(names(&two, 3), names(&none, 3));
        let row = cells(&two, 3);
        // seq, stamp_ns, count, then three poses of seven: the third blank.
        assert_eq!(row.len(), 3 + 3 * 7);
        assert_eq!(row[3 + 2 * 7..], vec![String::new(); 7][..]);
        assert_eq!(row[3 + 6], "1");
        assert_eq!(names(&none, 3)[3], "poses.0.position.x");
    }
}
