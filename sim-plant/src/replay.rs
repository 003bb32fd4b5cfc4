//! The physics alone, for what the lockstep stack costs on top of it: a run's TCP path (from
//! its trace) replayed in-process through the same scene's world, one sense and one step per
//! cycle as the plant does them, with no IPC, no controller and no supervisor.

use std::path::Path;
use std::time::{Duration, Instant};

use anyhow::{anyhow, bail, Context, Result};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use shared_types::schema::Scene;

use crate::world::World;

/// The TCP pose of every cycle of a trace written by the plant (`--trace`).
pub fn read_tcp_path(trace: &Path) -> Result<Vec<Isometry3<f64>>> {
    let text = std::fs::read_to_string(trace)
        .with_context(|| format!("cannot read trace {}", trace.display()))?;
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| anyhow!("{}: empty trace", trace.display()))?
        .split(',')
        .collect();
    let column = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .ok_or_else(|| anyhow!("{}: no column `{name}`", trace.display()))
    };
    let columns = [
        column("tcp_pose.position.x")?,
        column("tcp_pose.position.y")?,
        column("tcp_pose.position.z")?,
        column("tcp_pose.yaw")?,
    ];
    let mut path = Vec::new();
    for (number, line) in lines.enumerate() {
        let cells: Vec<&str> = line.split(',').collect();
        let mut values = [0.0; 4];
        for (value, &c) in values.iter_mut().zip(&columns) {
            let cell = cells.get(c).copied().unwrap_or("");
            *value = cell.parse().with_context(|| {
                format!(
                    "{}: row {}: `{cell}` is not a number",
                    trace.display(),
                    number + 2
                )
            })?;
        }
        let [x, y, z, yaw] = values;
        path.push(Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw),
        ));
    }
    if path.is_empty() {
        bail!("{}: no cycles", trace.display());
    }
    Ok(path)
}

/// Wall time of stepping the scene's world along `path`: per cycle one sense (the sensor model
/// the plant runs) and one step to the next pose. The world is built before the clock starts.
pub fn time_bare_steps(scene: &Scene, path: &[Isometry3<f64>]) -> Duration {
    let mut world = World::new(scene);
    let started = Instant::now();
    for pose in path.iter().skip(1) {
        std::hint::black_box(world.sense());
        world.step_to(pose);
    }
    started.elapsed()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_trace_gives_its_tcp_path_and_bad_cells_are_named() {
        let dir = std::env::temp_dir().join(format!("replay-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let good = dir.join("good.csv");
        std::fs::write(
            &good,
            "seq,tcp_pose.position.x,tcp_pose.position.y,tcp_pose.position.z,tcp_pose.yaw\n\
             0,0.1,0.2,0.03,0\n1,0.1,0.21,0.03,0.5\n# a note\n",
        )
        .unwrap();
        let path = read_tcp_path(&good).unwrap();
        assert_eq!(path.len(), 2);
        assert!((path[1].translation.vector.y - 0.21).abs() < 1e-12);
        assert!((path[1].rotation.angle() - 0.5).abs() < 1e-12);

        let bad = dir.join("bad.csv");
        std::fs::write(
            &bad,
            "seq,tcp_pose.position.x,tcp_pose.position.y,tcp_pose.position.z,tcp_pose.yaw\n\
             0,0.1,x,0.03,0\n",
        )
        .unwrap();
        let e = read_tcp_path(&bad).unwrap_err().to_string();
        assert!(e.contains("row 2") && e.contains("`x`"), "{e}");
        let none = dir.join("none.csv");
        std::fs::write(&none, "seq,tcp_pose.position.x\n").unwrap();
        assert!(read_tcp_path(&none).is_err());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
