//! Turning the admitted twist into the next command: frames, acceleration limits, integration
//! and the joint step. Pure functions, tested without a robot.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use runtime::gate::Admitted;
use runtime::plant::twist_in_world;

use crate::lwr::{
    dls_with_jacobian, Jacobian, JointVector, KinematicsError, Twist, JOINT_LIMITS_RAD,
    JOINT_SPEED_LIMITS_RAD_S,
};

/// Linear and angular velocity of the TCP, both in the robot base frame.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TcpTwist {
    /// m/s.
    pub linear: Vector3<f64>,
    /// rad/s.
    pub angular: Vector3<f64>,
}

impl TcpTwist {
    /// Standing still.
    pub fn zero() -> Self {
        TcpTwist::default()
    }

    /// The same twist expressed in the frame whose orientation in the base is `rotation`
    /// inverted, e.g. base to world with `rotation` = the base's orientation in the world.
    pub fn rotated(&self, rotation: &UnitQuaternion<f64>) -> TcpTwist {
        TcpTwist {
            linear: rotation * self.linear,
            angular: rotation * self.angular,
        }
    }
}

/// The admitted twist as a TCP twist in the base frame.
///
/// A tool-frame twist is turned by the measured TCP orientation (in the world), as the
/// simulated plant does; a world-frame twist by the base's orientation only.
pub fn admitted_in_base(
    admitted: &Admitted,
    tcp_in_world: &UnitQuaternion<f64>,
    base_in_world: &UnitQuaternion<f64>,
) -> TcpTwist {
    let (linear, angular) = twist_in_world(admitted, tcp_in_world);
    TcpTwist { linear, angular }.rotated(&base_in_world.inverse())
}

fn approach(current: &Vector3<f64>, target: &Vector3<f64>, max_change: f64) -> Vector3<f64> {
    let change = target - current;
    let norm = change.norm();
    if norm <= max_change {
        *target
    } else {
        current + change * (max_change / norm)
    }
}

/// Bounds the acceleration of the commanded motion. A hold (zero target) therefore brings the
/// motion to rest over a few cycles instead of in one: a jump in velocity is a jump in the
/// commanded acceleration the KRC passes to the drives.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TwistLimiter {
    current: TcpTwist,
}

impl TwistLimiter {
    /// At rest.
    pub fn new() -> Self {
        TwistLimiter::default()
    }

    /// The twist of the last step.
    pub fn current(&self) -> TcpTwist {
        self.current
    }

    /// Moves toward `target` by at most `max_linear_accel · dt` and `max_angular_accel · dt`
    /// (vector norms, so the direction of the change is kept), and returns the new twist.
    pub fn step(
        &mut self,
        target: &TcpTwist,
        max_linear_accel: f64,
        max_angular_accel: f64,
        dt: f64,
    ) -> TcpTwist {
        self.current = TcpTwist {
            linear: approach(&self.current.linear, &target.linear, max_linear_accel * dt),
            angular: approach(
                &self.current.angular,
                &target.angular,
                max_angular_accel * dt,
            ),
        };
        self.current
    }

    /// Replaces the twist of the last step, e.g. by one clamped to a boundary: the next step
    /// starts from what was commanded.
    pub fn set_current(&mut self, twist: TcpTwist) {
        self.current = twist;
    }

    /// Back to rest at once: for when the KRC is not executing commands, so nothing moves.
    pub fn reset(&mut self) {
        self.current = TcpTwist::zero();
    }
}

/// A pose moved by a twist (base frame) for `dt`: the origin along the linear velocity, the
/// orientation turned about the origin by the angular velocity.
pub fn integrate(pose: &Isometry3<f64>, twist: &TcpTwist, dt: f64) -> Isometry3<f64> {
    let translation = pose.translation.vector + twist.linear * dt;
    let rotation = UnitQuaternion::from_scaled_axis(twist.angular * dt) * pose.rotation;
    Isometry3::from_parts(Translation3::from(translation), rotation)
}

/// The flange's twist for a TCP twist, both in the base frame: the flange origin moves with
/// the TCP's velocity plus the rotation's lever `ω × (p_flange − p_tcp)`.
pub fn flange_twist(
    tcp: &TcpTwist,
    tcp_position: &Vector3<f64>,
    flange_position: &Vector3<f64>,
) -> Twist {
    let v = tcp.linear + tcp.angular.cross(&(flange_position - tcp_position));
    let w = tcp.angular;
    Twist::new(v.x, v.y, v.z, w.x, w.y, w.z)
}

/// Largest speed of a pose correction, m/s: enough for the few millimetres joint integration
/// drifts, far below pushing speeds, so a correction never becomes a motion of its own.
pub const MAX_CORRECTION_LINEAR: f64 = 0.01;
/// Largest angular speed of a pose correction, rad/s.
pub const MAX_CORRECTION_ANGULAR: f64 = 0.05;

fn capped(v: Vector3<f64>, max: f64) -> Vector3<f64> {
    let norm = v.norm();
    if norm > max {
        v * (max / norm)
    } else {
        v
    }
}

/// A twist that moves the TCP from `measured` toward `desired` (both in the base frame) at
/// `gain` times the error (1/s), capped at [`MAX_CORRECTION_LINEAR`] and
/// [`MAX_CORRECTION_ANGULAR`].
pub fn pose_correction(measured: &Isometry3<f64>, desired: &Isometry3<f64>, gain: f64) -> TcpTwist {
    let error = crate::lwr::pose_error(measured, desired);
    TcpTwist {
        linear: capped(error.fixed_rows::<3>(0) * gain, MAX_CORRECTION_LINEAR),
        angular: capped(error.fixed_rows::<3>(3) * gain, MAX_CORRECTION_ANGULAR),
    }
}

/// The per-joint speed caps the driver stays within, rad/s.
pub fn joint_speed_caps(scale: f64) -> JointVector {
    JointVector::from(JOINT_SPEED_LIMITS_RAD_S) * scale
}

/// One joint-position step for a flange twist: damped least squares with the given
/// (measured) Jacobian over `dt`, scaled as a whole so that no joint exceeds its cap.
/// Scaling all joints alike keeps the direction of the motion.
pub fn joint_step(
    jacobian: &Jacobian,
    flange_twist: &Twist,
    lambda: f64,
    dt: f64,
    caps: &JointVector,
) -> Result<JointVector, KinematicsError> {
    let qdot = dls_with_jacobian(jacobian, flange_twist, lambda)?;
    let scale = qdot
        .iter()
        .zip(caps.iter())
        .filter(|(v, _)| v.abs() > 0.0)
        .map(|(v, cap)| (cap / v.abs()).min(1.0))
        .fold(1.0, f64::min);
    Ok(qdot * (scale * dt))
}

/// A joint command kept `margin` inside the position limits: a joint that would go further
/// stops there while the others go on.
pub fn within_limits(q: &JointVector, margin: f64) -> JointVector {
    JointVector::from_fn(|i, _| {
        let limit = (JOINT_LIMITS_RAD[i] - margin).max(0.0);
        q[i].clamp(-limit, limit)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lwr::{forward_kinematics, jacobian};
    use runtime::gate::Admitted;
    use shared_types::status;
    use shared_types::Frame;

    fn admitted(linear: [f64; 3], angular: [f64; 3], frame: Frame) -> Admitted {
        Admitted {
            twist: shared_types::Twist { linear, angular },
            frame,
            status: 0,
            command_seq: Some(1),
        }
    }

    #[test]
    fn a_tool_frame_twist_is_turned_by_the_tcp_and_the_base() {
        // TCP yawed 90° in the world: tool y is world -x. Base yawed 90°: world -x is base -y.
        let yaw90 =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        let a = admitted([0.0, 0.05, 0.0], [0.0, 0.0, 0.2], Frame::Tool);
        let t = admitted_in_base(&a, &yaw90, &yaw90);
        assert!(
            (t.linear - Vector3::new(0.0, 0.05, 0.0)).norm() < 1e-12,
            "{t:?}"
        );
        assert!((t.angular - Vector3::new(0.0, 0.0, 0.2)).norm() < 1e-12);
        let t = admitted_in_base(&a, &yaw90, &UnitQuaternion::identity());
        assert!(
            (t.linear - Vector3::new(-0.05, 0.0, 0.0)).norm() < 1e-12,
            "{t:?}"
        );
        // A world-frame twist ignores the TCP orientation.
        let w = admitted([0.0, 0.05, 0.0], [0.0; 3], Frame::World);
        let t = admitted_in_base(&w, &yaw90, &yaw90);
        assert!(
            (t.linear - Vector3::new(0.05, 0.0, 0.0)).norm() < 1e-12,
            "{t:?}"
        );
        // A hold is zero in any frame.
        let hold = Admitted {
            status: status::HOLDING,
            ..admitted([0.0; 3], [0.0; 3], Frame::World)
        };
        assert_eq!(admitted_in_base(&hold, &yaw90, &yaw90), TcpTwist::zero());
    }

    #[test]
    fn the_limiter_bounds_the_change_per_cycle_and_keeps_its_direction() {
        let mut l = TwistLimiter::new();
        let target = TcpTwist {
            linear: Vector3::new(0.06, 0.08, 0.0),
            angular: Vector3::new(0.0, 0.0, 1.0),
        };
        let dt = 0.001;
        let first = l.step(&target, 1.0, 5.0, dt);
        assert!((first.linear.norm() - 0.001).abs() < 1e-15);
        assert!((first.linear.normalize() - target.linear.normalize()).norm() < 1e-12);
        assert!((first.angular.norm() - 0.005).abs() < 1e-15);
        // 0.1 m/s at 1 m/s² takes 100 cycles.
        for _ in 1..99 {
            l.step(&target, 1.0, 5.0, dt);
        }
        assert!(l.current().linear.norm() < 0.1);
        let reached = l.step(&target, 1.0, 5.0, dt);
        assert!((reached.linear - target.linear).norm() < 1e-12);
        // Once there, it stays exactly there.
        assert_eq!(l.step(&target, 1.0, 5.0, dt).linear, target.linear);
        // A hold ramps down the same way.
        let slower = l.step(&TcpTwist::zero(), 1.0, 5.0, dt);
        assert!((slower.linear.norm() - 0.099).abs() < 1e-12);
        l.reset();
        assert_eq!(l.current(), TcpTwist::zero());
    }

    #[test]
    fn integration_moves_the_origin_and_turns_about_it() {
        let start = Isometry3::translation(0.5, 0.0, 0.2);
        let t = TcpTwist {
            linear: Vector3::new(0.0, 0.1, 0.0),
            angular: Vector3::new(0.0, 0.0, 0.5),
        };
        let mut pose = start;
        for _ in 0..1000 {
            pose = integrate(&pose, &t, 0.001);
        }
        assert!((pose.translation.vector - Vector3::new(0.5, 0.1, 0.2)).norm() < 1e-12);
        assert!((pose.rotation.angle() - 0.5).abs() < 1e-9);
        assert!(
            (pose
                .rotation
                .axis()
                .map(|a| a.into_inner())
                .unwrap_or_default()
                - Vector3::z())
            .norm()
                < 1e-9
        );
    }

    #[test]
    fn the_flange_swings_around_a_turning_tcp() {
        // TCP 0.12 m below the flange, turning about z: the flange lies on the axis and does
        // not move; turning about x swings it sideways.
        let tcp = Vector3::new(0.5, 0.0, 0.1);
        let flange = Vector3::new(0.5, 0.0, 0.22);
        let about_z = TcpTwist {
            linear: Vector3::zeros(),
            angular: Vector3::new(0.0, 0.0, 1.0),
        };
        let f = flange_twist(&about_z, &tcp, &flange);
        assert!(f.fixed_rows::<3>(0).norm() < 1e-15);
        let about_x = TcpTwist {
            linear: Vector3::new(0.01, 0.0, 0.0),
            angular: Vector3::new(1.0, 0.0, 0.0),
        };
        let f = flange_twist(&about_x, &tcp, &flange);
        assert!((f.fixed_rows::<3>(0) - Vector3::new(0.01, -0.12, 0.0)).norm() < 1e-12);
        assert_eq!(f[3], 1.0);
    }

    #[test]
    fn joint_steps_follow_the_twist_within_the_caps() {
        let q = JointVector::from([0.1, 0.6, -0.2, -1.4, 0.3, 1.0, 0.2]);
        let j = jacobian(&q);
        let caps = joint_speed_caps(0.5);
        let dt = 0.001;
        // Slow: tracked exactly (to the damping's bias).
        let slow = Twist::new(0.02, -0.01, 0.0, 0.0, 0.0, 0.0);
        let dq = joint_step(&j, &slow, 1e-4, dt, &caps).expect("regular");
        let moved = crate::lwr::pose_error(&forward_kinematics(&q), &forward_kinematics(&(q + dq)));
        assert!((moved / dt - slow).norm() < 1e-3 * slow.norm(), "{moved:?}");
        // Fast: scaled down as a whole to the caps, direction kept.
        let fast = Twist::new(5.0, -2.5, 0.0, 0.0, 0.0, 0.0);
        let dq_fast = joint_step(&j, &fast, 1e-4, dt, &caps).expect("regular");
        let worst = dq_fast
            .iter()
            .zip(caps.iter())
            .map(|(d, c)| d.abs() / (c * dt))
            .fold(0.0, f64::max);
        assert!(
            (worst - 1.0).abs() < 1e-9,
            "largest joint at {worst} of its cap"
        );
        let dir = |v: &JointVector| v / v.norm();
        assert!((dir(&dq_fast) - dir(&dq)).norm() < 1e-6);
        // Bad input is refused, not turned into a command.
        assert!(joint_step(&j, &Twist::repeat(f64::NAN), 0.01, dt, &caps).is_err());
        assert!(joint_step(&j, &slow, 0.0, dt, &caps).is_err());
    }

    #[test]
    fn a_pose_correction_is_proportional_then_capped() {
        let measured = Isometry3::translation(0.5, 0.0, 0.2);
        let desired = Isometry3::translation(0.5, 0.001, 0.2);
        let c = pose_correction(&measured, &desired, 5.0);
        assert!((c.linear - Vector3::new(0.0, 0.005, 0.0)).norm() < 1e-12);
        assert_eq!(c.angular, Vector3::zeros());
        let far = Isometry3::from_parts(
            Translation3::new(0.6, 0.0, 0.2),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.5),
        );
        let c = pose_correction(&measured, &far, 5.0);
        assert!((c.linear.norm() - MAX_CORRECTION_LINEAR).abs() < 1e-12);
        assert!((c.angular.norm() - MAX_CORRECTION_ANGULAR).abs() < 1e-12);
        assert!(c.linear.x > 0.0 && c.angular.z > 0.0);
    }

    #[test]
    fn commands_stay_inside_the_position_limits() {
        let margin = 2f64.to_radians();
        let mut q = JointVector::zeros();
        q[1] = 3.0;
        q[3] = -3.0;
        q[0] = 1.0;
        let kept = within_limits(&q, margin);
        assert!((kept[1] - (JOINT_LIMITS_RAD[1] - margin)).abs() < 1e-15);
        assert!((kept[3] + (JOINT_LIMITS_RAD[3] - margin)).abs() < 1e-15);
        assert_eq!(kept[0], 1.0);
    }
}
