//! A per-cycle record of what the plant sensed and applied, kept in memory (preallocated, so
//! the cycle never allocates) and written as CSV at exit. Two lockstep runs of one task must
//! produce byte-identical files; floats are written in Rust's shortest round-trip form, so the
//! file is as exact as the numbers.
//!
//! A row is described like a message ([`shared_types::describe`]), out of the messages' own
//! parts ([`Wrench`], [`Twist`]): its columns are its leaves, named by their dotted paths as
//! the recording's CSV export names them (`tcp_pose.position.x`, `wrench.force.y`), so the
//! header and every row come from one walk and cannot drift apart, and a value has one name
//! in a trace and in a recording.

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result};
use nalgebra::Isometry3;
use runtime::gate::Admitted;
use shared_types::describe::{self, Described, Entries, Leaf, Role, VECTOR3};
use shared_types::{Twist, Wrench};

use crate::world::Sensed;

/// Where the TCP is: position and yaw.
#[derive(Debug, Clone, Copy, Default, Described)]
struct TcpSite {
    #[describe(axes = VECTOR3)]
    position: [f64; 3],
    yaw: f64,
}

/// Where the first object is in the plane: position and yaw.
#[derive(Debug, Clone, Copy, Default, Described)]
struct ObjectSite {
    x: f64,
    y: f64,
    yaw: f64,
}

/// One cycle. The names are the robot state's where the value is the same.
#[derive(Debug, Clone, Copy, Default, Described)]
struct Row {
    /// The cycle: the seq of its robot state.
    seq: u64,
    tcp_pose: TcpSite,
    /// The sensed wrench, in the tool frame.
    wrench: Wrench,
    /// The twist applied (after the gate and the protective limits).
    applied_twist: Twist,
    status: u32,
    /// `seq` of the command applied (`u64::MAX`: none, written -1).
    #[describe(seq_or_none)]
    command_seq: u64,
    /// The first object.
    object: ObjectSite,
}

/// Write the cells of `row`, each after a comma but the first.
fn write_row(out: &mut impl Write, row: &Row) -> std::io::Result<()> {
    let mut result = Ok(());
    let mut first = true;
    describe::leaves(row, Entries::Valid, &mut |_, field, leaf| {
        if result.is_err() {
            return;
        }
        let comma = if first { "" } else { "," };
        first = false;
        result = match leaf {
            Leaf::U64(u64::MAX) if matches!(field.role, Role::SeqOrNone) => {
                write!(out, "{comma}-1")
            }
            Leaf::U32(v) => write!(out, "{comma}{v}"),
            Leaf::U64(v) => write!(out, "{comma}{v}"),
            Leaf::F64(v) => write!(out, "{comma}{v}"),
            Leaf::Text(text) => write!(out, "{comma}{text}"),
            Leaf::Blank => write!(out, "{comma}"),
        };
    });
    result
}

/// The header: every column's dotted name.
/// The trace's columns of the applied twist (command frame), linear then angular: for readers
/// that replay a trace's commands.
pub const APPLIED_TWIST_COLUMNS: [&str; 6] = [
    "applied_twist.linear.x",
    "applied_twist.linear.y",
    "applied_twist.linear.z",
    "applied_twist.angular.x",
    "applied_twist.angular.y",
    "applied_twist.angular.z",
];

fn header() -> String {
    let mut names = Vec::new();
    describe::leaves(&Row::default(), Entries::Valid, &mut |path, _, _| {
        names.push(path.dotted())
    });
    names.join(",")
}

/// The trace of one run.
#[derive(Debug, Default)]
pub struct Trace {
    rows: Vec<Row>,
    dropped: u64,
}

fn yaw(iso: &Isometry3<f64>) -> f64 {
    iso.rotation.euler_angles().2
}

impl Trace {
    /// Room for `cycles` rows; more are counted but not kept.
    pub fn with_capacity(cycles: usize) -> Self {
        Self {
            rows: Vec::with_capacity(cycles),
            dropped: 0,
        }
    }

    /// Record one cycle.
    pub fn record(
        &mut self,
        cycle: u64,
        sensed: &Sensed,
        applied: &Admitted,
        first_object: Option<Isometry3<f64>>,
    ) {
        if self.rows.len() == self.rows.capacity() {
            self.dropped += 1;
            return;
        }
        let p = sensed.tcp.translation.vector;
        let object = first_object.map_or(ObjectSite::default(), |o| ObjectSite {
            x: o.translation.x,
            y: o.translation.y,
            yaw: yaw(&o),
        });
        self.rows.push(Row {
            seq: cycle,
            tcp_pose: TcpSite {
                position: [p.x, p.y, p.z],
                yaw: yaw(&sensed.tcp),
            },
            wrench: Wrench {
                force: sensed.force.into(),
                torque: sensed.torque.into(),
            },
            applied_twist: applied.twist,
            status: applied.status,
            command_seq: applied.command_seq.unwrap_or(u64::MAX),
            object,
        });
    }

    /// Write the CSV.
    pub fn write(&self, path: &Path) -> Result<()> {
        let file = std::fs::File::create(path)
            .with_context(|| format!("cannot create trace {}", path.display()))?;
        let mut out = std::io::BufWriter::new(file);
        writeln!(out, "{}", header())?;
        for row in &self.rows {
            write_row(&mut out, row)?;
            writeln!(out)?;
        }
        if self.dropped > 0 {
            writeln!(
                out,
                "# {} cycles not recorded: trace capacity reached",
                self.dropped
            )?;
        }
        out.flush()?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_applied_twist_columns_are_in_the_header() {
        let header = super::header();
        let columns: Vec<&str> = header.split(',').collect();
        for name in super::APPLIED_TWIST_COLUMNS {
            assert!(columns.contains(&name), "{name} not in {header}");
        }
    }

    use super::*;

    // The header is part of the trace files compared byte for byte across runs; its names
    // are the recording's CSV export's where the value is the same.
    #[test]
    fn the_header_names_the_columns_as_the_csv_export_does() {
        assert_eq!(
            header(),
            "seq,tcp_pose.position.x,tcp_pose.position.y,tcp_pose.position.z,tcp_pose.yaw,\
             wrench.force.x,wrench.force.y,wrench.force.z,\
             wrench.torque.x,wrench.torque.y,wrench.torque.z,\
             applied_twist.linear.x,applied_twist.linear.y,applied_twist.linear.z,\
             applied_twist.angular.x,applied_twist.angular.y,applied_twist.angular.z,\
             status,command_seq,object.x,object.y,object.yaw"
        );
    }

    #[test]
    fn a_row_has_a_cell_under_every_column() {
        let row = Row {
            seq: 3,
            tcp_pose: TcpSite {
                position: [0.5, -0.25, 0.0],
                yaw: 1.0,
            },
            wrench: Wrench {
                force: [1.0, 2.0, 3.0],
                torque: [4.0, 5.0, 6.0],
            },
            applied_twist: Twist {
                linear: [0.125, 0.0, 0.0],
                angular: [0.0, 0.0, -1.5],
            },
            status: 9,
            command_seq: u64::MAX,
            object: ObjectSite {
                x: 0.1,
                y: 0.2,
                yaw: 0.3,
            },
        };
        let written = |row: &Row| {
            let mut out = Vec::new();
            write_row(&mut out, row).unwrap();
            String::from_utf8(out).unwrap()
        };
        let text = written(&row);
        assert_eq!(
            text,
            "3,0.5,-0.25,0,1,1,2,3,4,5,6,0.125,0,0,0,0,-1.5,9,-1,0.1,0.2,0.3"
        );
        assert_eq!(text.split(',').count(), header().split(',').count());
        let applied = Row {
            command_seq: 41,
            ..row
        };
        assert!(written(&applied).contains(",9,41,"));
    }
}
