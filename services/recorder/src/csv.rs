//! CSV export of a run, one file per topic, for spreadsheets and quick scripts.
//!
//! Columns are named like the JSON fields in the recording (`tcp_pose.position.x`), so the
//! same name finds a value in Foxglove and in a spreadsheet. Every file that has a plant time
//! gets a `time_s` column first: the state's stamp, or for a command or a report the stamp of
//! the state it refers to.

use std::fmt::Display;
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use shared_types::{
    ActionCommand, ActionKind, ActionStatus, EndReason, LinkDiagnostics, ObjectPoses, Pose,
    RobotState, TwistCommand, MAX_OBJECTS,
};

use crate::channel::Channel;
use crate::json::PARAMS;
use crate::read::Run;

/// One row under construction: column names (used for the header) and values.
#[derive(Default)]
struct Cells {
    names: Vec<String>,
    values: Vec<String>,
}

impl Cells {
    fn put(&mut self, name: impl Into<String>, value: impl Display) {
        self.names.push(name.into());
        self.values.push(value.to_string());
    }

    fn text(&mut self, name: &str, value: &str) {
        self.names.push(name.to_string());
        self.values.push(quote(value));
    }

    fn blank(&mut self, name: impl Into<String>) {
        self.names.push(name.into());
        self.values.push(String::new());
    }

    fn time(&mut self, stamp_ns: Option<u64>) {
        match stamp_ns {
            Some(ns) => self.put("time_s", ns as f64 * 1e-9),
            None => self.blank("time_s"),
        }
    }

    fn vec3(&mut self, prefix: &str, v: [f64; 3]) {
        for (axis, value) in ["x", "y", "z"].into_iter().zip(v) {
            self.put(format!("{prefix}.{axis}"), value);
        }
    }

    fn pose(&mut self, prefix: &str, pose: Option<&Pose>) {
        let names = [
            "position.x",
            "position.y",
            "position.z",
            "orientation.x",
            "orientation.y",
            "orientation.z",
            "orientation.w",
        ];
        for (i, name) in names.into_iter().enumerate() {
            let name = format!("{prefix}.{name}");
            match pose {
                Some(p) if i < 3 => self.put(name, p.position[i]),
                Some(p) => self.put(name, p.orientation[i - 3]),
                None => self.blank(name),
            }
        }
    }
}

/// A text cell, quoted when it would otherwise break the row.
fn quote(value: &str) -> String {
    if value.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", value.replace('"', "\"\""))
    } else {
        value.to_string()
    }
}

fn state_row(_run: &Run, s: &RobotState, c: &mut Cells) {
    c.time(Some(s.stamp_ns));
    c.put("seq", s.seq);
    c.put("stamp_ns", s.stamp_ns);
    c.pose("tcp_pose", Some(&s.tcp_pose));
    c.vec3("tcp_twist.linear", s.tcp_twist.linear);
    c.vec3("tcp_twist.angular", s.tcp_twist.angular);
    c.vec3("wrench.force", s.wrench.force);
    c.vec3("wrench.torque", s.wrench.torque);
    c.put("wrench_frame", s.wrench_frame);
    c.put("status", s.status);
    match i64::try_from(s.applied_command_seq) {
        Ok(seq) => c.put("applied_command_seq", seq),
        Err(_) => c.blank("applied_command_seq"),
    }
    c.put("commands_missed", s.commands_missed);
    c.put("commands_clamped", s.commands_clamped);
    c.put("commands_rejected", s.commands_rejected);
}

fn command_row(run: &Run, m: &TwistCommand, c: &mut Cells) {
    c.time(run.stamp_of(m.answers_state));
    c.put("seq", m.seq);
    c.put("answers_state", m.answers_state);
    c.put("action_seq", m.action_seq);
    c.vec3("twist.linear", m.twist.linear);
    c.vec3("twist.angular", m.twist.angular);
    c.put("frame", m.frame);
    c.put("flags", m.flags);
}

fn action_row(_run: &Run, a: &ActionCommand, c: &mut Cells) {
    c.put("seq", a.seq);
    c.put("kind", a.kind);
    c.text(
        "kind_name",
        ActionKind::try_from(a.kind).map_or("unknown", ActionKind::name),
    );
    c.put("flags", a.flags);
    for field in PARAMS {
        c.put(format!("params.{}", field.name), (field.get)(&a.params));
    }
}

fn status_row(run: &Run, s: &ActionStatus, c: &mut Cells) {
    c.time(run.stamp_of(s.state_seq));
    c.put("action_seq", s.action_seq);
    c.put("state_seq", s.state_seq);
    c.put("outcome", s.outcome);
    c.put("reason", s.reason);
    c.text(
        "reason_name",
        EndReason::try_from(s.reason).map_or("unknown", EndReason::describe),
    );
    c.put("max_force", s.max_force);
    c.put("max_torque_z", s.max_torque_z);
    c.put("travelled", s.travelled);
    c.text("detail", s.detail());
}

fn objects_row(width: usize, o: &ObjectPoses, c: &mut Cells) {
    c.time(Some(o.stamp_ns));
    c.put("seq", o.seq);
    c.put("stamp_ns", o.stamp_ns);
    c.put("count", o.count);
    let valid = (o.count as usize).min(MAX_OBJECTS);
    for i in 0..width {
        c.pose(&format!("poses.{i}"), o.poses[..valid].get(i));
    }
}

fn link_row(_run: &Run, l: &LinkDiagnostics, c: &mut Cells) {
    c.time(Some(l.stamp_ns));
    c.put("seq", l.seq);
    c.put("stamp_ns", l.stamp_ns);
    c.put("state", l.state);
    c.put("quality", l.quality);
    c.put("answer_rate", l.answer_rate);
    c.put("latency", l.latency);
    c.put("jitter", l.jitter);
    c.put("misses", l.misses);
    c.put("malformed", l.malformed);
    c.put("commands_missed", l.commands_missed);
    c.put("last_fallback", l.last_fallback);
}

/// Write `rows` to `path`, the header taken from `template` (so that an empty topic still
/// gets its header row).
fn write_table<T>(
    path: &Path,
    template: &T,
    rows: &[T],
    mut columns: impl FnMut(&T, &mut Cells),
) -> Result<()> {
    let context = || format!("cannot write {}", path.display());
    let mut out = BufWriter::new(File::create(path).with_context(context)?);
    let mut header = Cells::default();
    columns(template, &mut header);
    writeln!(out, "{}", header.names.join(",")).with_context(context)?;
    for row in rows {
        let mut cells = Cells::default();
        columns(row, &mut cells);
        writeln!(out, "{}", cells.values.join(",")).with_context(context)?;
    }
    out.flush().with_context(context)
}

/// Where the CSV export of `channel` goes in `dir`.
pub fn csv_path(dir: &Path, channel: Channel) -> PathBuf {
    dir.join(format!("{}.csv", channel.leaf()))
}

/// Write one CSV file per topic into `dir` (created if missing), each with a header row, also
/// for topics with no messages. Returns the files, in [`Channel::ALL`] order.
pub fn export_csv(run: &Run, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let path = |channel| csv_path(dir, channel);
    // Enough object columns for the fullest message of the run.
    let width = run
        .object_poses
        .iter()
        .map(|o| (o.count as usize).min(MAX_OBJECTS))
        .max()
        .unwrap_or(0);
    let mut written = Vec::new();
    for channel in Channel::ALL {
        let file = path(channel);
        match channel {
            Channel::RobotState => {
                write_table(&file, &RobotState::default(), &run.states, |s, c| {
                    state_row(run, s, c)
                })
            }
            Channel::TwistCommand => {
                write_table(&file, &TwistCommand::default(), &run.commands, |m, c| {
                    command_row(run, m, c)
                })
            }
            Channel::ActionCommand => {
                write_table(&file, &ActionCommand::default(), &run.actions, |m, c| {
                    action_row(run, m, c)
                })
            }
            Channel::ActionStatus => {
                write_table(&file, &ActionStatus::default(), &run.statuses, |m, c| {
                    status_row(run, m, c)
                })
            }
            Channel::ObjectPoses => {
                write_table(&file, &ObjectPoses::default(), &run.object_poses, |m, c| {
                    objects_row(width, m, c)
                })
            }
            Channel::LinkDiagnostics => write_table(
                &file,
                &LinkDiagnostics::default(),
                &run.link_diagnostics,
                |m, c| link_row(run, m, c),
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

    #[test]
    fn the_header_names_as_many_cells_as_every_row() {
        let run = Run {
            states: vec![RobotState::default()],
            ..Default::default()
        };
        let mut header = Cells::default();
        state_row(&run, &RobotState::default(), &mut header);
        let mut row = Cells::default();
        state_row(
            &run,
            &RobotState {
                applied_command_seq: u64::MAX,
                ..Default::default()
            },
            &mut row,
        );
        assert_eq!(header.names, row.names);
        assert_eq!(header.names.len(), row.values.len());
        assert_eq!(header.names[0], "time_s");
        assert!(header.names.contains(&"wrench.torque.z".to_string()));
    }
}
