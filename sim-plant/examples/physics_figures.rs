//! The plant's contact physics in figures, with Rapier's own table friction and the plant's
//! side by side, and what a physics step costs with each (same scene, interleaved blocks):
//!
//! ```sh
//! cargo run --release -p sim-plant --example physics_figures              # everything
//! cargo run --release -p sim-plant --example physics_figures -- --step-cost # the cost only
//! ```

use nalgebra::Vector3;
use shared_types::schema::{default_task, Scene, TableFriction};
use sim_plant::validation::{push, slide, spin_down, PushCase, PushProtocol};
use sim_plant::world::World;
use std::time::Instant;

fn with(model: TableFriction) -> Scene {
    let mut scene = default_task().scene().clone();
    scene.physics.table_friction = model;
    scene
}

const MODELS: [TableFriction; 2] = [TableFriction::Rapier, TableFriction::Planar];

fn main() {
    println!("| check | Rapier's friction | the plant's |\n|---|---|---|");
    if std::env::args().any(|a| a == "--step-cost") {
        step_cost();
        return;
    }
    for heading in [0.0, 45.0, 90.0, 135.0, 180.0, 225.0, 270.0, 315.0] {
        let [r, p] = MODELS.map(|m| slide(&with(m), heading, 0.5, 0.06));
        println!(
            "| slide at {heading}°: µ_eff (µ 0.4), sideways speed | {:.3}, {:.1} mm/s | {:.3}, {:.1} mm/s |",
            r.effective_friction,
            r.lateral_speed * 1e3,
            p.effective_friction,
            p.lateral_speed * 1e3
        );
    }
    let (a, b): (f64, f64) = (0.2, 0.15);
    let analytic = 0.4 * 9.81 * (a * a + b * b).sqrt() / 2.0 / ((a * a + b * b) / 12.0);
    let [r, p] = MODELS.map(|m| spin_down(&with(m), 10.0, 0.05));
    println!("| spin-down, rad/s² (analytic {analytic:.1}) | {r:.1} | {p:.1} |");
    for pusher_friction in [0.1, 0.4] {
        for offset in [0.0, 0.03, 0.06, 0.09, 0.11] {
            let case = PushCase {
                offset,
                pusher_friction,
            };
            let [r, p] = MODELS.map(|m| push(&with(m), case, &PushProtocol::default()));
            println!(
                "| push, offset {:.0} cm, pusher µ {pusher_friction}: yaw, drift, penetration, weight on table | {:.2}°, {:.1} mm, {:.2} mm, {:.3} | {:.2}°, {:.1} mm, {:.2} mm, {:.3} |",
                offset * 100.0,
                r.yaw_deg,
                r.lateral_drift * 1e3,
                r.max_penetration * 1e3,
                r.weight_on_table,
                p.yaw_deg,
                p.lateral_drift * 1e3,
                p.max_penetration * 1e3,
                p.weight_on_table
            );
        }
    }
    step_cost();
}

/// Median step time of an off-centre push with each friction model, in interleaved blocks so
/// that the host's stalls fall on both alike.
fn step_cost() {
    let mut samples: [Vec<f64>; 2] = [Vec::new(), Vec::new()];
    for _block in 0..10 {
        for (k, model) in MODELS.iter().enumerate() {
            let mut scene = with(*model);
            scene.end_effector.start_position[0] = 0.04;
            let mut world = World::new(&scene);
            for i in 0..5000 {
                let twist = if i < 1200 {
                    Vector3::new(0.0, 0.0, -0.02)
                } else {
                    Vector3::new(0.0, 0.05, 0.0)
                };
                let start = Instant::now();
                world.step(twist, Vector3::zeros());
                samples[k].push(start.elapsed().as_secs_f64() * 1e6);
            }
        }
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let (r, p) = (median(&mut samples[0]), median(&mut samples[1]));
    println!(
        "| step cost, median µs (off-centre push, 50 000 steps each, interleaved) | {r:.1} | {p:.1} ({:.2}×) |",
        p / r
    );
}
