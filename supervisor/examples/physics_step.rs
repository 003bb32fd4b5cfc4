//! The cost of the physics alone: replays the commands of a lockstep run's trace through the
//! task's Rapier world in this one process, with no IPC, no controller and no supervisor, and
//! prints the mean step time next to the run's lockstep cycle (wall time per plant cycle), so
//! that their ratio is the price of running the stack as separate processes in lockstep.
//!
//!   supervisor run TASK --trace run.csv --summary run.json
//!   cargo run --release -p supervisor --example physics_step -- TASK run.csv run.json

use std::time::Instant;

use anyhow::{bail, Context, Result};
use nalgebra::{UnitQuaternion, Vector3};
use shared_types::schema::load_task_file;
use sim_plant::world::World;

fn main() -> Result<()> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let [task, trace, summary] = args.as_slice() else {
        bail!("usage: physics_step TASK TRACE.csv SUMMARY.json");
    };
    let task = load_task_file(task.as_ref()).map_err(|e| anyhow::anyhow!("{e}"))?;
    let text = std::fs::read_to_string(trace).with_context(|| format!("cannot read {trace}"))?;
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().context("empty trace")?.split(',').collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .context(name.to_string())
    };
    let yaw = col("tcp_pose.yaw")?;
    let command = sim_plant::trace::APPLIED_TWIST_COLUMNS
        .map(col)
        .into_iter()
        .collect::<Result<Vec<_>>>()?;
    // The commands in the world frame, as the plant applies them.
    let mut twists = Vec::new();
    for line in lines {
        let f: Vec<f64> = line.split(',').map(|v| v.parse().unwrap_or(0.0)).collect();
        let turn = UnitQuaternion::from_euler_angles(0.0, 0.0, f[yaw]);
        let v = |i: usize| Vector3::new(f[command[i]], f[command[i + 1]], f[command[i + 2]]);
        twists.push((turn * v(0), turn * v(3)));
    }
    let mut world = World::new(task.scene());
    let started = Instant::now();
    for (linear, angular) in &twists {
        world.step(*linear, *angular);
    }
    let step_us = started.elapsed().as_secs_f64() / twists.len().max(1) as f64 * 1e6;
    let run: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(summary).context("summary")?)?;
    let cycles = run["cycles"].as_f64().unwrap_or(0.0);
    let cycle_us = run["wall_s"].as_f64().unwrap_or(0.0) / cycles.max(1.0) * 1e6;
    println!(
        "{} steps: bare physics step {step_us:.1} µs, lockstep cycle {cycle_us:.1} µs \
         (wall time per cycle, start-up included), ratio {:.2}",
        twists.len(),
        cycle_us / step_us
    );
    Ok(())
}
