//! A per-cycle record of what the plant sensed and applied, kept in memory (preallocated, so
//! the cycle never allocates) and written as CSV at exit. Two lockstep runs of one task must
//! produce byte-identical files; floats are written in Rust's shortest round-trip form, so the
//! file is as exact as the numbers.

use std::io::Write;
use std::path::Path;

use anyhow::{Context, Result};
use nalgebra::Isometry3;
use runtime::gate::Admitted;

use crate::world::Sensed;

#[derive(Debug, Clone, Copy)]
struct Row {
    cycle: u64,
    tcp: [f64; 4],
    force: [f64; 3],
    torque: [f64; 3],
    command: [f64; 6],
    status: u32,
    command_seq: Option<u64>,
    object: [f64; 3],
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
        let object = first_object.map_or([0.0; 3], |o| [o.translation.x, o.translation.y, yaw(&o)]);
        let t = &applied.twist;
        self.rows.push(Row {
            cycle,
            tcp: [p.x, p.y, p.z, yaw(&sensed.tcp)],
            force: sensed.force.into(),
            torque: sensed.torque.into(),
            command: [
                t.linear[0],
                t.linear[1],
                t.linear[2],
                t.angular[0],
                t.angular[1],
                t.angular[2],
            ],
            status: applied.status,
            command_seq: applied.command_seq,
            object,
        });
    }

    /// Write the CSV.
    pub fn write(&self, path: &Path) -> Result<()> {
        let file = std::fs::File::create(path)
            .with_context(|| format!("cannot create trace {}", path.display()))?;
        let mut out = std::io::BufWriter::new(file);
        writeln!(
            out,
            "cycle,tcp_x,tcp_y,tcp_z,tcp_yaw,fx,fy,fz,tx,ty,tz,cmd_vx,cmd_vy,cmd_vz,cmd_wx,cmd_wy,cmd_wz,status,command_seq,obj_x,obj_y,obj_yaw"
        )?;
        for r in &self.rows {
            write!(out, "{}", r.cycle)?;
            for v in r
                .tcp
                .iter()
                .chain(&r.force)
                .chain(&r.torque)
                .chain(&r.command)
            {
                write!(out, ",{v}")?;
            }
            write!(out, ",{}", r.status)?;
            match r.command_seq {
                Some(seq) => write!(out, ",{seq}")?,
                None => write!(out, ",-1")?,
            }
            for v in &r.object {
                write!(out, ",{v}")?;
            }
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
