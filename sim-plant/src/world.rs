//! The Rapier world built from a scene: table, objects, the end-effector on a compliant
//! six-axis joint, and the force/torque sensor read from that joint's deflection.
//!
//! The robot flange ("wrist") is a kinematic body that follows the commanded twist exactly, as
//! a position-controlled arm would. The end-effector is a dynamic body without gravity (the real
//! tool's weight is compensated) tied to the wrist by spring-damper motors on all six axes: the
//! passive compliance of the paper's sponge and of a real sensor. What the sensor reports is the
//! spring-damper wrench, i.e. the wrench the environment applies to the tool in steady state.
//!
//! The friction between the objects and the table is the plant's own (see [`crate::friction`]):
//! Rapier solves the normal forces, and its friction for those pairs is switched off by a
//! contact hook. The scene's `physics.table_friction = "rapier"` keeps Rapier's instead.
//!
//! Solver settings follow what pushing needs: Coulomb
//! friction (the default model produces no tangential impulses, so off-centre pushes would not
//! turn anything), no contact recycling (it froze contact points while the tool slid along a
//! face), no sleeping, no CCD. With these, runs are bit-identical run to run.

use crate::friction::{self, PlanarInertia, Support};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use shared_types::schema::{FrictionCombine, Scene, Shape, TableFriction};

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
    object_surfaces: Vec<ObjectSurfaces>,
    table_collider: ColliderHandle,
    /// Whether the plant brings Rapier's object–table friction to the exact one.
    plant_friction: bool,
    /// Per object: the wrench that makes up the difference, applied through the next step.
    friction_corrections: Vec<Wrench>,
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

/// Below this speed a support point sticks to the table, m/s.
const STICKING_SPEED: f64 = 1e-5;
/// How much of the friction correction is kept per step while an object sticks: Rapier's own
/// friction holds a sticking object exactly, so the correction fades (in about 20 ms).
const STICK_FADE: f64 = 0.95;

/// A force and a torque about an object's centre of mass, world frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
struct Wrench {
    force: Vector3<f64>,
    torque: Vector3<f64>,
}

/// One point where an object rests on the table, as Rapier's step left it.
struct TableContact {
    /// From the object's centre of mass, world frame, m.
    offset: Vector3<f64>,
    /// The table's normal impulse over the step, N·s.
    normal_impulse: f64,
    /// Rapier's friction impulse on the object over the step, world frame, N·s.
    friction_impulse: Vector3<f64>,
}

/// The friction directions Rapier's Coulomb solver uses for a contact normal: its
/// deterministic basis (Pixar's branchless orthonormal basis), so that its friction impulses,
/// reported in that basis, can be read back in the world frame.
fn tangent_basis(normal: Vector3<f64>) -> [Vector3<f64>; 2] {
    let sign = 1.0f64.copysign(normal.z);
    let a = -1.0 / (sign + normal.z);
    let b = normal.x * normal.y * a;
    let first = Vector3::new(b, sign + normal.y * normal.y * a, -normal.y);
    [first, normal.cross(&first)]
}

/// An object's colliders and the friction coefficient it has with the table.
struct ObjectSurfaces {
    colliders: Vec<ColliderHandle>,
    table_friction: f64,
}

/// The coefficient two surfaces have together, by the rule [`FrictionCombine`] documents
/// (the table's rule is `min`).
fn combined_friction(table: f64, object: f64, rule: FrictionCombine) -> f64 {
    match rule {
        FrictionCombine::Min => table.min(object),
        FrictionCombine::Max => table.max(object),
    }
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
) -> Vec<ColliderHandle> {
    let total_volume: f64 = shapes.iter().map(volume).sum();
    shapes
        .iter()
        .map(|shape| {
            colliders.insert_with_parent(
                collider(shape)
                    .mass((mass * volume(shape) / total_volume) as f32)
                    .friction(friction as f32)
                    .friction_combine_rule(combine_rule(combine))
                    .build(),
                body,
                bodies,
            )
        })
        .collect()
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
        let plant_solves_friction = scene.physics.table_friction == TableFriction::Planar;
        let table_collider = colliders.insert_with_parent(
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
        let mut object_surfaces = Vec::new();
        for object in &scene.objects {
            let pose = yaw_pose(object.position, object.yaw_deg);
            let handle = bodies.insert(
                RigidBodyBuilder::dynamic()
                    .pose(iso_f32(&pose))
                    .can_sleep(false)
                    .build(),
            );
            let shapes = attach_shapes(
                &mut bodies,
                &mut colliders,
                handle,
                &object.shapes,
                object.mass,
                (object.friction, object.friction_combine),
            );
            objects.push(handle);
            object_surfaces.push(ObjectSurfaces {
                colliders: shapes,
                table_friction: combined_friction(
                    t.friction,
                    object.friction,
                    object.friction_combine,
                ),
            });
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
            object_surfaces,
            table_collider,
            plant_friction: plant_solves_friction,
            friction_corrections: vec![Wrench::default(); scene.objects.len()],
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
        if self.plant_friction {
            self.apply_table_friction();
        }
    }

    /// Where object `index` rests on the table, as Rapier's last step left it.
    fn supports(&self, index: usize, centre: &Vector3<f64>) -> Vec<TableContact> {
        let mut supports = Vec::new();
        for collider in &self.object_surfaces[index].colliders {
            let Some(pair) = self
                .narrow_phase
                .contact_pair(self.table_collider, *collider)
            else {
                continue;
            };
            // The point on the object's surface and the impulses on the object, from
            // whichever side of the pair it is (Rapier reports them for the first).
            let object_first = pair.collider1 == *collider;
            let sign = if object_first { 1.0 } else { -1.0 };
            let pose = *self.colliders[*collider].position();
            for manifold in pair.solver_manifolds() {
                let basis = tangent_basis(-vec_f64(manifold.data.normal));
                for point in &manifold.points {
                    if point.data.impulse <= 0.0 {
                        continue;
                    }
                    let local = if object_first {
                        point.local_p1
                    } else {
                        point.local_p2
                    };
                    let tangent = point.data.tangent_impulse;
                    supports.push(TableContact {
                        offset: vec_f64(pose * local) - centre,
                        normal_impulse: point.data.impulse as f64,
                        friction_impulse: (basis[0] * tangent.x as f64
                            + basis[1] * tangent.y as f64)
                            * sign,
                    });
                }
            }
        }
        supports
    }

    /// Bring Rapier's object–table friction to the exact one (see [`crate::friction`]).
    ///
    /// Rapier's friction stays in its solve, so that every other contact (a tool dragging an
    /// object, an object on another) feels the table's resistance within the step. What it
    /// lacks is made up by a correcting wrench on the object, carried into the next step as
    /// an external force and torque, where Rapier's contacts answer it like any load: the
    /// correction is the exact friction of this step (solved from the velocity the step would
    /// have left without any table friction) less what Rapier and the previous correction
    /// gave. It includes the friction's tipping moment (friction acts at the base, below the
    /// centre of mass). Where the object sticks, Rapier's friction holds it exactly and the
    /// correction fades, so no force lingers on an object at rest.
    fn apply_table_friction(&mut self) {
        let dt = self.dt;
        for index in 0..self.objects.len() {
            let handle = self.objects[index];
            let centre = vec_f64(self.bodies[handle].center_of_mass());
            let contacts = self.supports(index, &centre);
            let mu = self.object_surfaces[index].table_friction;
            let previous = self.friction_corrections[index];
            let body = &mut self.bodies[handle];
            body.reset_forces(false);
            body.reset_torques(false);
            if contacts.is_empty() {
                self.friction_corrections[index] = Wrench::default();
                continue;
            }
            let inertia = PlanarInertia {
                mass: body.mass() as f64,
                yaw_inertia: yaw_inertia(body),
            };
            // The table friction this step applied: Rapier's and the previous correction.
            let rapier_force: Vector3<f64> = contacts.iter().map(|c| c.friction_impulse).sum();
            let rapier_torque: Vector3<f64> = contacts
                .iter()
                .map(|c| c.offset.cross(&c.friction_impulse))
                .sum();
            let applied_force = rapier_force + previous.force * dt;
            let applied_torque = rapier_torque + previous.torque * dt;
            let (linear, angular) = (vec_f64(body.linvel()), vec_f64(body.angvel()));
            let without_friction = Vector3::new(
                linear.x - applied_force.x / inertia.mass,
                linear.y - applied_force.y / inertia.mass,
                angular.z - applied_torque.z / inertia.yaw_inertia,
            );
            let supports: Vec<Support> = contacts
                .iter()
                .map(|c| Support {
                    offset: c.offset.xy(),
                    normal_impulse: c.normal_impulse,
                })
                .collect();
            let exact = friction::solve(&inertia, without_friction, &supports, mu);
            let exact_force: Vector3<f64> = exact
                .impulses
                .iter()
                .map(|p| Vector3::new(p.x, p.y, 0.0))
                .sum();
            let exact_torque: Vector3<f64> = contacts
                .iter()
                .zip(&exact.impulses)
                .map(|(c, p)| c.offset.cross(&Vector3::new(p.x, p.y, 0.0)))
                .sum();
            let mut correction = Wrench {
                force: previous.force + (exact_force - applied_force) / dt,
                torque: previous.torque + (exact_torque - applied_torque) / dt,
            };
            let sticks = supports
                .iter()
                .all(|s| crate::friction::point_speed(&exact.velocity, &s.offset) < STICKING_SPEED);
            if sticks {
                correction.force *= STICK_FADE;
                correction.torque *= STICK_FADE;
            }
            body.add_force(v(correction.force.into()), false);
            body.add_torque(v(correction.torque.into()), false);
            self.friction_corrections[index] = correction;
        }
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

    /// Rapier's friction impulse from the table on object `index` over the last step, world
    /// frame, N·s.
    pub fn table_friction_impulse(&self, index: usize) -> Vector3<f64> {
        let centre = vec_f64(self.bodies[self.objects[index]].center_of_mass());
        self.supports(index, &centre)
            .iter()
            .map(|contact| contact.friction_impulse)
            .sum()
    }

    /// Linear and angular velocity of object `index` (scene order), world frame.
    pub fn object_velocity(&self, index: usize) -> (Vector3<f64>, Vector3<f64>) {
        let body = &self.bodies[self.objects[index]];
        (vec_f64(body.linvel()), vec_f64(body.angvel()))
    }

    /// Set the velocity of object `index`: the start of a free slide or spin, for validating
    /// the contact physics against theory.
    pub fn set_object_velocity(
        &mut self,
        index: usize,
        linear: Vector3<f64>,
        angular: Vector3<f64>,
    ) {
        let body = &mut self.bodies[self.objects[index]];
        body.set_linvel(v(linear.into()), true);
        body.set_angvel(v(angular.into()), true);
    }

    /// The table's upward force on object `index` over the last step, N.
    pub fn table_normal_force(&self, index: usize) -> f64 {
        let centre = vec_f64(self.bodies[self.objects[index]].center_of_mass());
        self.supports(index, &centre)
            .iter()
            .map(|contact| contact.normal_impulse)
            .sum::<f64>()
            / self.dt
    }

    /// The deepest penetration of the tool into object `index` now, m (0 when apart).
    pub fn tool_penetration(&self, index: usize) -> f64 {
        let mut deepest = 0.0f64;
        for tool_collider in self.bodies[self.tool].colliders() {
            for collider in &self.object_surfaces[index].colliders {
                let Some(pair) = self.narrow_phase.contact_pair(*tool_collider, *collider) else {
                    continue;
                };
                for manifold in pair.solver_manifolds() {
                    for point in &manifold.points {
                        deepest = deepest.max(-point.dist as f64);
                    }
                }
            }
        }
        deepest
    }

    /// World pose of the tool body (for traces and tests).
    pub fn tool_pose(&self) -> Isometry3<f64> {
        iso_f64(self.bodies[self.tool].position())
    }
}

/// A body's moment of inertia about the vertical through its centre of mass.
fn yaw_inertia(body: &RigidBody) -> f64 {
    let props = &body.mass_properties().local_mprops;
    let frame: UnitQuaternion<f32> = (body.rotation() * props.principal_inertia_local_frame).into();
    let principal = props.principal_inertia();
    (0..3)
        .map(|k| {
            let axis = frame * Vector3::<f32>::ith(k, 1.0);
            principal[k] as f64 * (axis.z as f64).powi(2)
        })
        .sum()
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
