//! Canonical experiments on the plant's world, for checking its contact physics against
//! theory and against an independent engine: a free slide, a free spin, and an open-loop push
//! by the scene's pusher at constant speed.
//!
//! They run on the world exactly as the stack builds it from a scene (the same solver settings,
//! the compliant sensor joint, the plant's own table friction), driven through the same
//! [`World::step`] the plant loop calls, on the scene's first object.

use crate::world::World;
use nalgebra::Vector3;
use serde::Serialize;
use shared_types::schema::Scene;

/// Steps the world takes to settle before an experiment starts.
const SETTLE_STEPS: usize = 300;

/// The scene with the tool parked far from the objects, for experiments without it.
fn without_tool(scene: &Scene) -> Scene {
    let mut scene = scene.clone();
    scene.end_effector.start_position = [
        scene.table.size[0] / 2.0 - 0.05,
        scene.table.size[1] / 2.0 - 0.05,
        0.3,
    ];
    scene
}

/// A free slide of the first object, started at `speed` (m/s) along the heading `heading_deg`
/// (world, from +x): the deceleration measured as a coefficient (`a / g`) along the motion and
/// the speed it gained across it over `duration` s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Slide {
    /// Heading of the motion, degrees.
    pub heading_deg: f64,
    /// Deceleration along the motion over gravity: µ for a correct Coulomb contact.
    pub effective_friction: f64,
    /// Speed across the original heading at the end, m/s.
    pub lateral_speed: f64,
    /// Spin picked up, rad/s.
    pub spin: f64,
}

/// Slide the first object of `scene` freely along `heading_deg`.
pub fn slide(scene: &Scene, heading_deg: f64, speed: f64, duration: f64) -> Slide {
    let mut world = World::new(&without_tool(scene));
    settle(&mut world);
    let heading = Vector3::new(
        heading_deg.to_radians().cos(),
        heading_deg.to_radians().sin(),
        0.0,
    );
    world.set_object_velocity(0, heading * speed, Vector3::zeros());
    // A few steps for the contact to take the new motion, then measure over `duration`.
    hold(&mut world, 10);
    let start = world.object_velocity(0).0;
    let steps = (duration / world.dt()).round() as usize;
    hold(&mut world, steps);
    let (end, spin) = world.object_velocity(0);
    let gravity = scene.physics.gravity.abs();
    let elapsed = steps as f64 * world.dt();
    Slide {
        heading_deg,
        effective_friction: (start - end).dot(&heading) / elapsed / gravity,
        lateral_speed: (end - heading * end.dot(&heading)).xy().norm(),
        spin: spin.z,
    }
}

/// The first object's spin-down from `rate` rad/s: the measured angular deceleration, rad/s².
pub fn spin_down(scene: &Scene, rate: f64, duration: f64) -> f64 {
    let mut world = World::new(&without_tool(scene));
    settle(&mut world);
    world.set_object_velocity(0, Vector3::zeros(), Vector3::new(0.0, 0.0, rate));
    hold(&mut world, 10);
    let start = world.object_velocity(0).1.z;
    let steps = (duration / world.dt()).round() as usize;
    hold(&mut world, steps);
    let end = world.object_velocity(0).1.z;
    (start - end) / (steps as f64 * world.dt())
}

/// One open-loop push: the pusher's centre `offset` m along the object's face from the
/// object's centre, its face friction `pusher_friction`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PushCase {
    /// Offset of the pusher's centre from the object's centre along the pushed face, m.
    pub offset: f64,
    /// The pusher face's friction coefficient.
    pub pusher_friction: f64,
}

/// What a push did to the object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PushOutcome {
    /// The case pushed.
    pub case: PushCase,
    /// The object's yaw at the end, degrees.
    pub yaw_deg: f64,
    /// Its displacement across the push direction at the end, m.
    pub lateral_drift: f64,
    /// Its displacement along the push direction at the end, m.
    pub advance: f64,
    /// The deepest the pusher went into the object during the push, m.
    pub max_penetration: f64,
    /// The table's normal force on the object over its weight, averaged over the second half
    /// of the push (steady pushing, past the impact).
    pub weight_on_table: f64,
}

/// The push protocol, in the scene's frame: the tool starts where the scene puts it (in front
/// of the object's −y face), is lowered to `height` above the table, then moves along +y at
/// `speed` for `distance`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PushProtocol {
    /// TCP height above the table while pushing, m (negative: pressed into the table).
    pub height: f64,
    /// Push speed, m/s.
    pub speed: f64,
    /// Distance the tool travels along +y, m.
    pub distance: f64,
}

impl Default for PushProtocol {
    fn default() -> Self {
        Self {
            height: 0.01,
            speed: 0.05,
            distance: 0.25,
        }
    }
}

/// Push the first object of `scene` open loop.
pub fn push(scene: &Scene, case: PushCase, protocol: &PushProtocol) -> PushOutcome {
    let mut scene = scene.clone();
    let object = scene.objects[0].position;
    scene.end_effector.start_position[0] = object[0] + case.offset;
    scene.end_effector.friction = case.pusher_friction;
    let weight = scene.objects[0].mass * scene.physics.gravity.abs();
    let mut world = World::new(&scene);
    settle(&mut world);
    let dt = world.dt();
    // Down to the push height at 2 cm/s.
    let descent = scene.end_effector.start_position[2] - protocol.height;
    for _ in 0..(descent.abs() / 0.02 / dt).round() as usize {
        world.step(
            Vector3::new(0.0, 0.0, -0.02 * descent.signum()),
            Vector3::zeros(),
        );
    }
    hold(&mut world, 200);
    let start = first_pose(&world);
    let mut max_penetration = 0.0f64;
    let (mut load, mut load_steps) = (0.0, 0);
    let steps = (protocol.distance / protocol.speed / dt).round() as usize;
    for step in 0..steps {
        world.step(Vector3::new(0.0, protocol.speed, 0.0), Vector3::zeros());
        max_penetration = max_penetration.max(world.tool_penetration(0));
        if step >= steps / 2 {
            load += world.table_normal_force(0);
            load_steps += 1;
        }
    }
    let end = first_pose(&world);
    let moved = end.translation.vector - start.translation.vector;
    PushOutcome {
        case,
        yaw_deg: (end.rotation * start.rotation.inverse())
            .euler_angles()
            .2
            .to_degrees(),
        lateral_drift: moved.x,
        advance: moved.y,
        max_penetration,
        weight_on_table: load / load_steps.max(1) as f64 / weight,
    }
}

fn first_pose(world: &World) -> nalgebra::Isometry3<f64> {
    world
        .object_poses()
        .next()
        .expect("the scene has an object")
}

fn settle(world: &mut World) {
    hold(world, SETTLE_STEPS);
}

fn hold(world: &mut World, steps: usize) {
    for _ in 0..steps {
        world.step(Vector3::zeros(), Vector3::zeros());
    }
}
