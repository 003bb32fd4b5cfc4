//! The Rapier world built from a scene: table, objects, the end-effector on a compliant
//! six-axis joint, and the force/torque sensor read from that joint's deflection.
//!
//! The robot flange ("wrist") is a kinematic body that follows the commanded twist exactly, as
//! a position-controlled arm would. The end-effector is a dynamic body without gravity (the real
//! tool's weight is compensated) tied to the wrist by spring-damper motors on all six axes: the
//! passive compliance of the paper's sponge and of a real sensor. What the sensor reports is the
//! spring-damper wrench, i.e. the wrench the environment applies to the tool in steady state.
//!
//! Solver settings follow what pushing needs: Coulomb
//! friction (the default model produces no tangential impulses, so off-centre pushes would not
//! turn anything), no contact recycling (it froze contact points while the tool slid along a
//! face), no sleeping, no CCD. With these, runs are bit-identical run to run.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use shared_types::schema::{FrictionCombine, Scene, Shape};

/// Measured and true state of the world after a step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sensed {
    /// TCP pose (the wrist, carried down to the TCP) in the world.
    pub tcp: Isometry3<f64>,
    /// TCP linear velocity in the world, m/s.
    pub tcp_linear: Vector3<f64>,
    /// TCP angular velocity in the world, rad/s.
    pub tcp_angular: Vector3<f64>,
    /// Sensor force in the tool frame, N.
    pub force: Vector3<f64>,
    /// Sensor torque in the tool frame about the sensor origin, N·m.
    pub torque: Vector3<f64>,
}

/// The simulated world.
pub struct World {
    gravity: Vector,
    params: IntegrationParameters,
    pipeline: PhysicsPipeline,
    islands: IslandManager,
    broad_phase: DefaultBroadPhase,
    narrow_phase: NarrowPhase,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    impulse_joints: ImpulseJointSet,
    multibody_joints: MultibodyJointSet,
    soft_bodies: SoftBodySet,
    ccd: CCDSolver,
    wrist: RigidBodyHandle,
    tool: RigidBodyHandle,
    objects: Vec<RigidBodyHandle>,
    /// Wrist pose in the world (sensor origin, tool orientation), integrated from commands in
    /// f64 so that slow motions do not lose resolution.
    wrist_pose: Isometry3<f64>,
    wrist_linear: Vector3<f64>,
    wrist_angular: Vector3<f64>,
    sensor_height: f64,
    linear_stiffness: Vector3<f64>,
    angular_stiffness: Vector3<f64>,
    linear_damping: Vector3<f64>,
    angular_damping: Vector3<f64>,
    dt: f64,
}

fn v(a: [f64; 3]) -> Vector {
    Vector::new(a[0] as f32, a[1] as f32, a[2] as f32)
}

fn iso_f64(pose: &Pose) -> Isometry3<f64> {
    let iso: Isometry3<f32> = (*pose).into();
    iso.cast::<f64>()
}

fn iso_f32(iso: &Isometry3<f64>) -> Pose {
    let iso32: Isometry3<f32> = iso.cast::<f32>();
    iso32.into()
}

fn yaw_pose(position: [f64; 3], yaw_deg: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(position[0], position[1], position[2]),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw_deg.to_radians()),
    )
}

/// Volume of a shape, for splitting an object's mass over its shapes.
fn volume(shape: &Shape) -> f64 {
    match shape {
        Shape::Box { size, .. } => size[0] * size[1] * size[2],
        Shape::Sphere { radius, .. } => 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3),
        Shape::Cylinder { radius, height, .. } => std::f64::consts::PI * radius * radius * height,
    }
}

/// A collider for a shape; cylinders are rotated so that their axis is z (Rapier's is y).
fn collider(shape: &Shape) -> ColliderBuilder {
    match shape {
        Shape::Box {
            size,
            offset,
            yaw_deg,
        } => ColliderBuilder::cuboid(
            (size[0] / 2.0) as f32,
            (size[1] / 2.0) as f32,
            (size[2] / 2.0) as f32,
        )
        .position(iso_f32(&yaw_pose(*offset, *yaw_deg))),
        Shape::Sphere { radius, offset } => {
            ColliderBuilder::ball(*radius as f32).translation(v(*offset))
        }
        Shape::Cylinder {
            radius,
            height,
            offset,
        } => ColliderBuilder::cylinder((*height / 2.0) as f32, *radius as f32).position(iso_f32(
            &Isometry3::from_parts(
                Translation3::new(offset[0], offset[1], offset[2]),
                UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2),
            ),
        )),
    }
}

/// Rapier's rule for a surface: where two surfaces disagree, its higher-ranked rule wins
/// (Max over Min), which is what [`FrictionCombine`] documents.
fn combine_rule(combine: FrictionCombine) -> CoefficientCombineRule {
    match combine {
        FrictionCombine::Min => CoefficientCombineRule::Min,
        FrictionCombine::Max => CoefficientCombineRule::Max,
    }
}

/// Give a body its colliders, the mass split over the shapes by volume.
fn attach_shapes(
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
    body: RigidBodyHandle,
    shapes: &[Shape],
    mass: f64,
    (friction, combine): (f64, FrictionCombine),
) {
    let total_volume: f64 = shapes.iter().map(volume).sum();
    for shape in shapes {
        colliders.insert_with_parent(
            collider(shape)
                .mass((mass * volume(shape) / total_volume) as f32)
                .friction(friction as f32)
                .friction_combine_rule(combine_rule(combine))
                .build(),
            body,
            bodies,
        );
    }
}

impl World {
    /// Build the world of a validated scene.
    pub fn new(scene: &Scene) -> Self {
        let dt = scene.physics.dt;
        let params = IntegrationParameters {
            dt: dt as f32,
            num_solver_iterations: scene.physics.solver_iterations as usize,
            friction_model: FrictionModel::Coulomb,
            contact_recycling: false,
            contact_softness: SpringCoefficients {
                natural_frequency: scene.physics.contact_frequency as f32,
                ..SpringCoefficients::contact_defaults()
            },
            static_contact_softness: SpringCoefficients {
                natural_frequency: scene.physics.table_contact_frequency as f32,
                ..SpringCoefficients::contact_static_defaults()
            },
            ..IntegrationParameters::default()
        };
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let mut impulse_joints = ImpulseJointSet::new();

        // Table: its top face is the plane z = 0.
        let t = &scene.table;
        let table = bodies.insert(
            RigidBodyBuilder::fixed()
                .translation(Vector::new(0.0, 0.0, -(t.size[2] / 2.0) as f32))
                .build(),
        );
        colliders.insert_with_parent(
            ColliderBuilder::cuboid(
                (t.size[0] / 2.0) as f32,
                (t.size[1] / 2.0) as f32,
                (t.size[2] / 2.0) as f32,
            )
            .friction(t.friction as f32)
            .friction_combine_rule(CoefficientCombineRule::Min)
            .build(),
            table,
            &mut bodies,
        );

        let mut objects = Vec::new();
        for object in &scene.objects {
            let pose = yaw_pose(object.position, object.yaw_deg);
            let handle = bodies.insert(
                RigidBodyBuilder::dynamic()
                    .pose(iso_f32(&pose))
                    .can_sleep(false)
                    .build(),
            );
            attach_shapes(
                &mut bodies,
                &mut colliders,
                handle,
                &object.shapes,
                object.mass,
                (object.friction, object.friction_combine),
            );
            objects.push(handle);
        }

        // The tool (TCP frame) and the wrist (sensor origin, above the TCP).
        let ee = &scene.end_effector;
        let sensor = &scene.sensor;
        let tcp_pose = yaw_pose(ee.start_position, ee.start_yaw_deg);
        let lift = Translation3::new(0.0, 0.0, sensor.height_above_tcp);
        let wrist_pose = lift * tcp_pose;
        let tool = bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(iso_f32(&tcp_pose))
                .gravity_scale(0.0)
                .can_sleep(false)
                .build(),
        );
        attach_shapes(
            &mut bodies,
            &mut colliders,
            tool,
            &ee.shapes,
            ee.mass,
            (ee.friction, ee.friction_combine),
        );
        let wrist = bodies.insert(
            RigidBodyBuilder::kinematic_position_based()
                .pose(iso_f32(&wrist_pose))
                .build(),
        );
        let mut joint = GenericJointBuilder::new(JointAxesMask::empty())
            .local_anchor1(Vector::ZERO)
            .local_anchor2(Vector::new(0.0, 0.0, sensor.height_above_tcp as f32))
            .contacts_enabled(false);
        let axes = [
            (
                JointAxis::LinX,
                sensor.linear_stiffness[0],
                sensor.linear_damping[0],
            ),
            (
                JointAxis::LinY,
                sensor.linear_stiffness[1],
                sensor.linear_damping[1],
            ),
            (
                JointAxis::LinZ,
                sensor.linear_stiffness[2],
                sensor.linear_damping[2],
            ),
            (
                JointAxis::AngX,
                sensor.angular_stiffness[0],
                sensor.angular_damping[0],
            ),
            (
                JointAxis::AngY,
                sensor.angular_stiffness[1],
                sensor.angular_damping[1],
            ),
            (
                JointAxis::AngZ,
                sensor.angular_stiffness[2],
                sensor.angular_damping[2],
            ),
        ];
        for (axis, stiffness, damping) in axes {
            joint = joint
                .set_motor(axis, 0.0, 0.0, stiffness as f32, damping as f32)
                .motor_model(axis, MotorModel::ForceBased);
        }
        impulse_joints.insert(wrist, tool, joint.build(), true);

        Self {
            gravity: Vector::new(0.0, 0.0, scene.physics.gravity as f32),
            params,
            pipeline: PhysicsPipeline::new(),
            islands: IslandManager::new(),
            broad_phase: DefaultBroadPhase::default(),
            narrow_phase: NarrowPhase::new(),
            bodies,
            colliders,
            impulse_joints,
            multibody_joints: MultibodyJointSet::new(),
            soft_bodies: SoftBodySet::new(),
            ccd: CCDSolver::new(),
            wrist,
            tool,
            objects,
            wrist_pose,
            wrist_linear: Vector3::zeros(),
            wrist_angular: Vector3::zeros(),
            sensor_height: sensor.height_above_tcp,
            linear_stiffness: Vector3::from(sensor.linear_stiffness),
            angular_stiffness: Vector3::from(sensor.angular_stiffness),
            linear_damping: Vector3::from(sensor.linear_damping),
            angular_damping: Vector3::from(sensor.angular_damping),
            dt,
        }
    }

    /// The physics step, s.
    pub fn dt(&self) -> f64 {
        self.dt
    }

    /// Move the wrist by the twist (world frame) for one step and advance the physics.
    pub fn step(&mut self, linear: Vector3<f64>, angular: Vector3<f64>) {
        let dt = self.dt;
        let rotation = UnitQuaternion::from_scaled_axis(angular * dt) * self.wrist_pose.rotation;
        let translation = self.wrist_pose.translation.vector + linear * dt;
        self.wrist_pose = Isometry3::from_parts(Translation3::from(translation), rotation);
        self.wrist_linear = linear;
        self.wrist_angular = angular;
        self.advance();
    }

    /// Move the TCP to `tcp` (world frame) over one step and advance the physics: for a caller
    /// that owns the robot's motion (an emulated arm whose kinematics place the flange).
    pub fn step_to(&mut self, tcp: &Isometry3<f64>) {
        let wrist = Translation3::new(0.0, 0.0, self.sensor_height) * tcp;
        let delta = wrist.translation.vector - self.wrist_pose.translation.vector;
        let turn = (wrist.rotation * self.wrist_pose.rotation.inverse()).scaled_axis();
        self.wrist_linear = delta / self.dt;
        self.wrist_angular = turn / self.dt;
        self.wrist_pose = wrist;
        self.advance();
    }

    /// The current TCP pose (world frame), as [`World::sense`] reports it.
    pub fn tcp_pose(&self) -> Isometry3<f64> {
        Translation3::new(0.0, 0.0, -self.sensor_height) * self.wrist_pose
    }

    fn advance(&mut self) {
        let target = iso_f32(&self.wrist_pose);
        if let Some(wrist) = self.bodies.get_mut(self.wrist) {
            wrist.set_next_kinematic_position(target);
        }
        self.pipeline.step(
            self.gravity,
            &self.params,
            &mut self.islands,
            &mut self.broad_phase,
            &mut self.narrow_phase,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.impulse_joints,
            &mut self.multibody_joints,
            &mut self.soft_bodies,
            &mut self.ccd,
            &(),
            &(),
        );
    }

    /// What the robot measures now.
    pub fn sense(&self) -> Sensed {
        let wrist = self.wrist_pose;
        let tool = &self.bodies[self.tool];
        let tool_pose = iso_f64(tool.position());
        // The tool's sensor anchor, seen from the wrist: the deflection of the compliant joint.
        let anchor = tool_pose * Translation3::new(0.0, 0.0, self.sensor_height);
        let deflection = wrist.inverse() * anchor;
        let linear_deflection = deflection.translation.vector;
        let angular_deflection = deflection.rotation.scaled_axis();
        // Relative velocity of the anchor, in the wrist frame.
        let tool_linvel = vec_f64(tool.linvel());
        let tool_angvel = vec_f64(tool.angvel());
        let arm = anchor.translation.vector - tool_pose.translation.vector;
        let anchor_vel = tool_linvel + tool_angvel.cross(&arm);
        let wrist_inv = wrist.rotation.inverse();
        let rel_linvel = wrist_inv * (anchor_vel - self.wrist_linear);
        let rel_angvel = wrist_inv * (tool_angvel - self.wrist_angular);
        // The environment holds the tool away from the spring's rest: the spring-damper wrench
        // it takes to do so is what the environment applies, as a real sensor reads it.
        let force = self.linear_stiffness.component_mul(&linear_deflection)
            + self.linear_damping.component_mul(&rel_linvel);
        let torque = self.angular_stiffness.component_mul(&angular_deflection)
            + self.angular_damping.component_mul(&rel_angvel);
        Sensed {
            tcp: self.tcp_pose(),
            tcp_linear: self.wrist_linear,
            tcp_angular: self.wrist_angular,
            force,
            torque,
        }
    }

    /// World poses of the objects, in scene order.
    pub fn object_poses(&self) -> impl Iterator<Item = Isometry3<f64>> + '_ {
        self.objects
            .iter()
            .map(|h| iso_f64(self.bodies[*h].position()))
    }

    /// World pose of the tool body (for traces and tests).
    pub fn tool_pose(&self) -> Isometry3<f64> {
        iso_f64(self.bodies[self.tool].position())
    }
}

fn vec_f64(v: Vector) -> Vector3<f64> {
    Vector3::new(v.x as f64, v.y as f64, v.z as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::schema::default_task;

    fn world() -> World {
        World::new(default_task().scene())
    }

    #[test]
    fn free_tool_reads_zero_wrench() {
        let mut w = world();
        for _ in 0..200 {
            w.step(Vector3::zeros(), Vector3::zeros());
        }
        let s = w.sense();
        assert!(s.force.norm() < 1e-3, "{:?}", s.force);
        assert!(s.torque.norm() < 1e-4, "{:?}", s.torque);
    }

    #[test]
    fn pressing_on_the_table_reads_an_upward_force() {
        let mut w = world();
        // Descend 3 cm to the table, then 5 mm further into the compliant joint.
        for _ in 0..1750 {
            w.step(Vector3::new(0.0, 0.0, -0.02), Vector3::zeros());
        }
        for _ in 0..300 {
            w.step(Vector3::zeros(), Vector3::zeros());
        }
        let s = w.sense();
        // 2e3 N/m in z times about 5 mm of wrist travel past contact.
        assert!(s.force.z > 5.0 && s.force.z < 15.0, "{:?}", s.force);
        // Whatever lateral force the pressed tool carries, the table's friction must hold it
        // (averaged coefficient 0.4).
        let lateral = (s.force.x.powi(2) + s.force.y.powi(2)).sqrt();
        assert!(lateral <= 0.4 * s.force.z + 0.05, "{:?}", s.force);
    }

    #[test]
    fn off_centre_push_has_the_torque_sign_of_the_alignment_law() {
        // The tool's centre is 4 cm to +x of the block's centre: the contact centroid lies at
        // -x in the tool frame, so tau_z = x_c * F_y > 0 with F_y < 0, and v_x = -k tau_z < 0
        // moves the tool toward the block's centre.
        let mut w = world();
        for _ in 0..1400 {
            w.step(Vector3::new(0.0, 0.0, -0.02), Vector3::zeros());
        }
        for _ in 0..2500 {
            w.step(Vector3::new(0.0, 0.03, 0.0), Vector3::zeros());
        }
        let s = w.sense();
        assert!(s.force.y < -1.0, "{:?}", s.force);
        assert!(s.torque.z > 0.01, "{:?}", s.torque);
    }

    #[test]
    fn stepping_to_poses_matches_stepping_by_twists() {
        let mut by_twist = world();
        let mut by_pose = world();
        for _ in 0..1500 {
            by_twist.step(Vector3::new(0.0, 0.01, -0.02), Vector3::new(0.0, 0.0, 0.05));
            let target = by_twist.tcp_pose();
            by_pose.step_to(&target);
        }
        let (a, b) = (by_twist.sense(), by_pose.sense());
        assert!((a.tcp.translation.vector - b.tcp.translation.vector).norm() < 1e-9);
        assert!(
            (a.force - b.force).norm() < 1e-3,
            "{:?} vs {:?}",
            a.force,
            b.force
        );
    }

    #[test]
    fn the_world_is_deterministic() {
        let run = || {
            let mut w = world();
            for i in 0..1500 {
                let vy = if i > 500 { 0.05 } else { 0.0 };
                w.step(Vector3::new(0.0, vy, -0.01), Vector3::new(0.0, 0.0, 0.01));
            }
            (w.sense(), w.object_poses().collect::<Vec<_>>())
        };
        assert_eq!(run(), run());
    }
}
