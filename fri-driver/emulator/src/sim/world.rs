//! The emulated arm in the simulated plant's physics world: each cycle the world's TCP goes
//! where the arm's kinematics put it, and the wrench of the simulated contact becomes the
//! wrench the emulated KRC estimates.

use anyhow::{bail, Context, Result};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use shared_types::schema::Scene;
use shared_types::ObjectPoses;
use sim_plant::world::World;

use fri_driver::lwr::{forward_kinematics, inverse_kinematics, JointVector};
use fri_driver::mounting::{shift_wrench, Mounting};

/// Iterations and tolerance of the start-pose solution: far more than needed, solved once.
const IK_ITERATIONS: usize = 500;
const IK_TOLERANCE: f64 = 1e-10;
const IK_DAMPING: f64 = 0.05;

/// The arm's base and tool placed in a physics world.
pub struct WorldCoupling {
    world: World,
    mounting: Mounting,
    sensor_height: f64,
    substeps: u32,
    tcp: Isometry3<f64>,
}

/// The scene's start pose of the TCP, in the world.
pub fn start_tcp(scene: &Scene) -> Isometry3<f64> {
    let ee = &scene.end_effector;
    let [x, y, z] = ee.start_position;
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), ee.start_yaw_deg.to_radians()),
    )
}

/// Joint positions that put the TCP at the scene's start pose, solved from `seed`.
pub fn start_joints(scene: &Scene, mounting: &Mounting, seed: &JointVector) -> Result<JointVector> {
    let target = mounting.flange_in_base(&start_tcp(scene));
    let q = inverse_kinematics(&target, seed, IK_DAMPING, IK_ITERATIONS, IK_TOLERANCE)
        .with_context(|| {
            let p = target.translation.vector;
            format!(
                "the arm cannot reach the scene's start pose (flange at ({:.3}, {:.3}, {:.3}) m \
                 in the base frame) from the seed {:?}: move the base (--base-position) or \
                 give another seed (--seed-joints)",
                p.x,
                p.y,
                p.z,
                seed.as_slice()
            )
        })?;
    Ok(q)
}

impl WorldCoupling {
    /// The world of `scene` with the arm mounted per `mounting`, stepped `cycle_s / dt` times
    /// per emulator cycle (the cycle must be a whole number of physics steps).
    pub fn new(scene: &Scene, mounting: Mounting, cycle_s: f64) -> Result<Self> {
        let dt = scene.physics.dt;
        let ratio = cycle_s / dt;
        let substeps = ratio.round();
        if !(substeps >= 1.0 && (ratio - substeps).abs() < 1e-6) {
            bail!(
                "the FRI cycle ({:.1} ms) must be a whole number of physics steps ({:.3} ms)",
                cycle_s * 1e3,
                dt * 1e3
            );
        }
        let world = World::new(scene);
        let tcp = world.tcp_pose();
        Ok(WorldCoupling {
            world,
            mounting,
            sensor_height: scene.sensor.height_above_tcp,
            // At most 100 ms / the smallest dt the schema allows: far below u32::MAX.
            substeps: substeps as u32,
            tcp,
        })
    }

    /// The mounting.
    pub fn mounting(&self) -> &Mounting {
        &self.mounting
    }

    /// The world's TCP, where the last step put it.
    pub fn tcp(&self) -> Isometry3<f64> {
        self.tcp
    }

    /// Moves the world's TCP to where joints `q` put it, over one cycle, and returns the
    /// wrench the simulated sensor reads, as the emulated KRC takes it: base frame, torque
    /// about the flange origin, natural order.
    pub fn step(&mut self, q: &JointVector) -> [f64; 6] {
        let flange = forward_kinematics(q);
        let target = self.mounting.tcp_in_world(&flange);
        let from = self.tcp;
        for i in 1..=self.substeps {
            let s = f64::from(i) / f64::from(self.substeps);
            let position = from.translation.vector.lerp(&target.translation.vector, s);
            let rotation = from.rotation.slerp(&target.rotation, s);
            self.world.step_to(&Isometry3::from_parts(
                Translation3::from(position),
                rotation,
            ));
        }
        self.tcp = target;
        self.sensed_wrench(&flange)
    }

    /// The sensor's wrench turned from the tool frame about the sensor point (the wrist,
    /// `height_above_tcp` above the TCP in the world) into the base frame about the flange.
    fn sensed_wrench(&self, flange_in_base: &Isometry3<f64>) -> [f64; 6] {
        let sensed = self.world.sense();
        let sensor_in_world = Translation3::new(0.0, 0.0, self.sensor_height) * sensed.tcp;
        let sensor_in_base = self.mounting.base_in_world.inverse() * sensor_in_world;
        // The flange as seen from the sensor frame: shifting the wrench there gives it in
        // flange coordinates about the flange origin.
        let flange_in_sensor = sensor_in_base.inverse() * flange_in_base;
        let (force, torque) = shift_wrench(&flange_in_sensor, &sensed.force, &sensed.torque);
        let to_base = flange_in_base.rotation;
        let (f, t) = (to_base * force, to_base * torque);
        [f.x, f.y, f.z, t.x, t.y, t.z]
    }

    /// The ground truth of the objects, stamped with the emulator's cycle.
    pub fn object_poses(&self, seq: u64, stamp_ns: u64) -> ObjectPoses {
        runtime::plant::object_poses(seq, stamp_ns, self.world.object_poses())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::KrcConfig;
    use shared_types::schema::default_task;

    fn seed() -> JointVector {
        JointVector::from(KrcConfig::default().initial_joints)
    }

    #[test]
    fn the_start_joints_put_the_tcp_at_the_scene_start() {
        let task = default_task();
        let mounting = Mounting::default();
        let q = start_joints(task.scene(), &mounting, &seed()).expect("reachable");
        let tcp = mounting.tcp_in_world(&forward_kinematics(&q));
        let want = start_tcp(task.scene());
        assert!((tcp.translation.vector - want.translation.vector).norm() < 1e-9);
        assert!(tcp.rotation.angle_to(&want.rotation) < 1e-9);
        assert!(fri_driver::lwr::within_joint_limits(&q));
    }

    #[test]
    fn an_unreachable_start_is_refused_with_a_hint() {
        let task = default_task();
        let far = Mounting::new([3.0, 0.0, 0.0], 0.0, [0.0, 0.0, 0.12], [0.0, 180.0, 0.0]);
        let err = start_joints(task.scene(), &far, &seed()).expect_err("out of reach");
        assert!(format!("{err:#}").contains("--base-position"), "{err:#}");
    }

    #[test]
    fn the_cycle_must_be_whole_physics_steps() {
        let task = default_task();
        assert!(WorldCoupling::new(task.scene(), Mounting::default(), 0.0015).is_err());
        assert!(WorldCoupling::new(task.scene(), Mounting::default(), 0.002).is_ok());
    }

    #[test]
    fn pressing_on_the_table_reads_upward_in_the_tool_frame() {
        let task = default_task();
        let mounting = Mounting::default();
        let mut q = start_joints(task.scene(), &mounting, &seed()).expect("reachable");
        let mut coupling = WorldCoupling::new(task.scene(), mounting, 0.001).expect("1 ms");
        // Descend 3 cm to the table and 5 mm into the compliant wrist, 10 µm per cycle.
        let start = start_tcp(task.scene());
        for k in 1..=3500 {
            let tcp = Translation3::new(0.0, 0.0, -1e-5 * f64::from(k)) * start;
            q = inverse_kinematics(&mounting.flange_in_base(&tcp), &q, 0.05, 20, 1e-12)
                .expect("small step");
            coupling.step(&q);
        }
        let mut wrench = [0.0; 6];
        for _ in 0..300 {
            wrench = coupling.step(&q);
        }
        // In the base frame (z up), the table pushes up; torques about the flange are small
        // because the force acts on the flange axis.
        assert!(wrench[2] > 5.0 && wrench[2] < 15.0, "{wrench:?}");
        // Seen by the driver, in the tool frame about the TCP, it is up as well.
        let flange = forward_kinematics(&q);
        let f_flange = flange.rotation.inverse() * Vector3::new(wrench[0], wrench[1], wrench[2]);
        let t_flange = flange.rotation.inverse() * Vector3::new(wrench[3], wrench[4], wrench[5]);
        let (f_tool, _) = mounting.flange_wrench_to_tool(&f_flange, &t_flange);
        assert!((f_tool.z - wrench[2]).abs() < 1e-9, "{f_tool:?}");
    }

    #[test]
    fn ground_truth_lists_the_scene_objects() {
        let task = default_task();
        let coupling = WorldCoupling::new(task.scene(), Mounting::default(), 0.001).expect("1 ms");
        let truth = coupling.object_poses(7, 7_000_000);
        assert_eq!(truth.count as usize, task.scene().objects.len());
        assert_eq!(truth.seq, 7);
    }
}
