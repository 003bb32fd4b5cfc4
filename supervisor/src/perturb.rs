//! Small perturbations of a task, for rates rather than one deterministic run: the initial
//! poses of the objects and of the tool by a few millimetres (and the objects' yaw by a few
//! degrees), every friction coefficient by up to ±10 %, and a fresh sensor-noise seed.

use shared_types::schema::ResolvedTask;

use crate::sweep::SplitMix;

/// Largest shift of an initial position along x and along y, m.
pub const POSITION_M: f64 = 0.003;
/// Largest turn of an object's initial yaw, degrees.
pub const YAW_DEG: f64 = 2.0;
/// Largest relative change of a friction coefficient.
pub const FRICTION_SHARE: f64 = 0.1;
/// The task file's ceiling on a friction coefficient.
const FRICTION_MAX: f64 = 2.0;

/// The task perturbed by the draw of `seed`.
pub fn perturb(task: &ResolvedTask, seed: u64) -> ResolvedTask {
    let mut rng = SplitMix::new(seed);
    let mut task = task.clone();
    let scene = task
        .task
        .scene
        .as_mut()
        .expect("a resolved task holds its scene");
    let friction = |value: f64, rng: &mut SplitMix| {
        (value * rng.between(1.0 - FRICTION_SHARE, 1.0 + FRICTION_SHARE)).min(FRICTION_MAX)
    };
    scene.table.friction = friction(scene.table.friction, &mut rng);
    let tool = &mut scene.end_effector;
    tool.friction = friction(tool.friction, &mut rng);
    tool.start_position[0] += rng.between(-POSITION_M, POSITION_M);
    tool.start_position[1] += rng.between(-POSITION_M, POSITION_M);
    for object in &mut scene.objects {
        object.friction = friction(object.friction, &mut rng);
        object.position[0] += rng.between(-POSITION_M, POSITION_M);
        object.position[1] += rng.between(-POSITION_M, POSITION_M);
        object.yaw_deg += rng.between(-YAW_DEG, YAW_DEG);
    }
    scene.sensor.errors.seed = rng.next_u64() >> 32;
    task
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::schema::default_task;

    #[test]
    fn perturbations_are_small_seeded_and_different() {
        let base = default_task();
        let a = perturb(&base, 1);
        assert_eq!(a, perturb(&base, 1));
        assert_ne!(a, perturb(&base, 2));
        let (s, b) = (a.scene(), base.scene());
        let block = (&s.objects[0], &b.objects[0]);
        assert!((block.0.position[0] - block.1.position[0]).abs() <= POSITION_M);
        assert!((block.0.yaw_deg - block.1.yaw_deg).abs() <= YAW_DEG);
        assert!((s.table.friction / b.table.friction - 1.0).abs() <= FRICTION_SHARE);
        assert_ne!(s.sensor.errors.seed, b.sensor.errors.seed);
        // The task is otherwise the same: the goal, the actions.
        assert_eq!(a.task.goal, base.task.goal);
        assert_eq!(a.task.actions, base.task.actions);
    }
}
