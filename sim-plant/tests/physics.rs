//! The plant's contact physics against theory, on the default scene as the stack builds it
//! (a 2 kg block, 0.20 × 0.15 × 0.10 m, µ 0.4 on the table; a 15 cm flat pusher on the
//! compliant sensor joint). The figures these checks stand on are in the README's physics
//! section; `cargo run --release -p sim-plant --example physics_figures` prints them.

use shared_types::schema::{default_task, Scene, TableFriction};
use sim_plant::validation::{push, slide, spin_down, PushCase, PushProtocol};

fn scene() -> Scene {
    default_task().scene().clone()
}

const MU: f64 = 0.4;

#[test]
fn a_freely_sliding_block_decelerates_at_mu_g_in_eight_directions() {
    let scene = scene();
    for step in 0..8 {
        let heading = step as f64 * 45.0;
        let s = slide(&scene, heading, 0.5, 0.06);
        let error = (s.effective_friction - MU).abs() / MU;
        assert!(
            error < 0.02,
            "heading {heading}°: µ_eff {}",
            s.effective_friction
        );
        // It keeps its heading: no sideways drift, no spin picked up.
        assert!(s.lateral_speed < 0.002, "heading {heading}°: {s:?}");
        assert!(s.spin.abs() < 0.02, "heading {heading}°: {s:?}");
    }
}

#[test]
fn rapiers_own_table_friction_is_low_along_the_blocks_short_side() {
    // Why the plant solves the table friction itself: with Rapier's, the same slide along y
    // decelerates as if µ were about 0.35. Should a Rapier release fix this, this test says so.
    let mut scene = scene();
    scene.physics.table_friction = TableFriction::Rapier;
    let s = slide(&scene, 90.0, 0.5, 0.06);
    assert!(s.effective_friction < 0.95 * MU, "{s:?}");
}

#[test]
fn a_block_spinning_on_its_four_corners_slows_at_the_analytic_rate() {
    let scene = scene();
    let (a, b, m, g) = (0.20f64, 0.15f64, 2.0, 9.81);
    // Each corner carries a quarter of the weight at radius r: torque µ m g r.
    let radius = (a * a + b * b).sqrt() / 2.0;
    let expected = MU * m * g * radius / (m * (a * a + b * b) / 12.0);
    let measured = spin_down(&scene, 10.0, 0.05);
    assert!(
        (measured - expected).abs() < 0.02 * expected,
        "{measured} rad/s² against {expected}"
    );
}

#[test]
fn a_centred_flat_push_does_not_turn_the_block() {
    let outcome = push(
        &scene(),
        PushCase {
            offset: 0.0,
            pusher_friction: 0.1,
        },
        &PushProtocol::default(),
    );
    assert!(outcome.advance > 0.15, "{outcome:?}");
    assert!(outcome.yaw_deg.abs() < 0.2, "{outcome:?}");
    assert!(outcome.lateral_drift.abs() < 0.001, "{outcome:?}");
}

#[test]
fn rotation_sets_in_where_the_contact_stops_spanning_the_centre() {
    // The pusher is 15 cm wide: its contact spans the block's centre up to a 7.5 cm offset.
    // Inside, the push is stable (what yaw there is comes from the sensor's yaw spring, about
    // 0.1° per cm of offset); outside, the block turns away.
    let scene = scene();
    let protocol = PushProtocol::default();
    for pusher_friction in [0.1, 0.4] {
        let at = |offset| {
            push(
                &scene,
                PushCase {
                    offset,
                    pusher_friction,
                },
                &protocol,
            )
        };
        let inside = at(0.06);
        let outside = at(0.09);
        assert!(inside.yaw_deg.abs() < 1.0, "{inside:?}");
        assert!(outside.yaw_deg.abs() > 10.0, "{outside:?}");
    }
}

#[test]
fn the_pusher_sinks_less_than_a_third_of_a_millimetre_into_the_block() {
    // The target is a fifth of a millimetre; the default contact stiffness (60 Hz) gives 0.3 mm
    // in a stable push. 200 Hz gives 0.05 mm, but with it the push regulation of two
    // scenarios (3.2d, 3.4b) stalls.
    for pusher_friction in [0.1, 0.4] {
        let outcome = push(
            &scene(),
            PushCase {
                offset: 0.03,
                pusher_friction,
            },
            &PushProtocol::default(),
        );
        assert!(outcome.max_penetration < 0.00035, "{outcome:?}");
    }
}

#[test]
fn the_table_carries_the_weight_of_a_block_pushed_with_a_slippery_face() {
    // At rest the table carries the weight to the per mille. While pushed, Rapier's friction
    // at the pusher's face takes part of it (3.5 % with a PTFE face, µ 0.1; 7–11 % at µ 0.4):
    // a residual of Rapier's contact solver the plant does not correct, bounded here.
    let outcome = push(
        &scene(),
        PushCase {
            offset: 0.0,
            pusher_friction: 0.1,
        },
        &PushProtocol::default(),
    );
    assert!((outcome.weight_on_table - 1.0).abs() < 0.05, "{outcome:?}");
    let mut world = sim_plant::world::World::new(&scene());
    for _ in 0..500 {
        world.step(nalgebra::Vector3::zeros(), nalgebra::Vector3::zeros());
    }
    let at_rest = world.table_normal_force(0) / (2.0 * 9.81);
    assert!((at_rest - 1.0).abs() < 0.001, "{at_rest}");
}
