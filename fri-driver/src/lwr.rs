//! Kinematic model of the KUKA LWR 4+ (7 revolute joints, f64).
//!
//! Standard (distal) Denavit–Hartenberg convention: link i is `Rz(q_i) Tz(d_i) Tx(a_i)
//! Rx(alpha_i)`. With the published LWR 4+ table below, all `a_i` are zero, the arm points
//! straight up at `q = 0` and the joint axes in that pose are z, −y, z, y, z, −y, z in the
//! base frame. Joints are indexed in chain order, as in the FRI joint arrays.
//!
//! Twists and Jacobian rows are `[vx, vy, vz, wx, wy, wz]`: linear velocity of the flange
//! origin and angular velocity, both in the base frame.

use std::f64::consts::FRAC_PI_2;

use nalgebra::{Isometry3, Matrix6, SMatrix, SVector, Translation3, UnitQuaternion, Vector3};
use thiserror::Error;

/// Number of joints.
pub const N_JOINTS: usize = 7;

/// Joint positions, velocities or torques, in chain order.
pub type JointVector = SVector<f64, N_JOINTS>;
/// Geometric Jacobian, rows `vx vy vz wx wy wz`, base frame.
pub type Jacobian = SMatrix<f64, 6, N_JOINTS>;
/// Twist `[vx, vy, vz, wx, wy, wz]`, base frame.
pub type Twist = SVector<f64, 6>;

/// Height of the shoulder (joint 2 axis) above the base, m.
pub const BASE_TO_SHOULDER: f64 = 0.31;
/// Shoulder to elbow (joint 4 axis), m.
pub const UPPER_ARM: f64 = 0.4;
/// Elbow to wrist (joint 6 axis), m.
pub const FOREARM: f64 = 0.39;
/// Wrist to flange, m.
pub const FLANGE: f64 = 0.078;

/// One row of the DH table. The joint position is the DH angle directly: the LWR 4+ needs
/// no angle offsets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DhRow {
    /// Link length along the new x axis, m.
    pub a: f64,
    /// Link offset along the previous z axis, m.
    pub d: f64,
    /// Link twist about the new x axis, rad.
    pub alpha: f64,
}

const fn dh(a: f64, d: f64, alpha: f64) -> DhRow {
    DhRow { a, d, alpha }
}

/// Standard DH parameters of the LWR 4+, base to flange (a, d, alpha).
pub const DH: [DhRow; N_JOINTS] = [
    dh(0.0, BASE_TO_SHOULDER, FRAC_PI_2),
    dh(0.0, 0.0, -FRAC_PI_2),
    dh(0.0, UPPER_ARM, -FRAC_PI_2),
    dh(0.0, 0.0, FRAC_PI_2),
    dh(0.0, FOREARM, FRAC_PI_2),
    dh(0.0, 0.0, -FRAC_PI_2),
    dh(0.0, FLANGE, 0.0),
];

/// Joint position limits, ± degrees.
pub const JOINT_LIMITS_DEG: [f64; N_JOINTS] = [170.0, 120.0, 170.0, 120.0, 170.0, 120.0, 170.0];
/// Joint speed caps, degrees/s.
pub const JOINT_SPEED_LIMITS_DEG_S: [f64; N_JOINTS] =
    [120.0, 120.0, 160.0, 160.0, 250.0, 220.0, 220.0];
/// Joint position limits, ± rad.
pub const JOINT_LIMITS_RAD: [f64; N_JOINTS] = to_radians(JOINT_LIMITS_DEG);
/// Joint speed caps, rad/s.
pub const JOINT_SPEED_LIMITS_RAD_S: [f64; N_JOINTS] = to_radians(JOINT_SPEED_LIMITS_DEG_S);

const fn to_radians(deg: [f64; N_JOINTS]) -> [f64; N_JOINTS] {
    let mut rad = [0.0; N_JOINTS];
    let mut i = 0;
    while i < N_JOINTS {
        rad[i] = deg[i].to_radians();
        i += 1;
    }
    rad
}

/// Whether every joint is within its position limit (inclusive).
pub fn within_joint_limits(q: &JointVector) -> bool {
    q.iter()
        .zip(JOINT_LIMITS_RAD)
        .all(|(&qi, lim)| qi.abs() <= lim)
}

/// Why an inverse differential kinematics step could not be computed.
#[derive(Clone, Copy, Debug, PartialEq, Error)]
pub enum KinematicsError {
    /// Damping must be finite and positive: without it the step is unbounded near
    /// singularities such as the stretched-out zero pose.
    #[error("damping lambda must be finite and > 0, got {0}")]
    InvalidDamping(f64),
    /// A joint position or twist component is NaN or infinite.
    #[error("joint positions and twist must be finite")]
    NonFiniteInput,
    /// `J Jᵀ + λ² I` could not be factorised (the damping is negligible next to `J Jᵀ`).
    #[error("damped least-squares system is singular for lambda = {0}; increase the damping")]
    Singular(f64),
    /// The inverse kinematics did not reach the target pose within its iterations (the pose
    /// is out of reach, or only reachable outside the joint limits from this seed).
    #[error(
        "inverse kinematics did not converge: {position_error_m:.2e} m and \
         {rotation_error_rad:.2e} rad from the target after {iterations} iterations"
    )]
    NoConvergence {
        /// Remaining distance to the target, m.
        position_error_m: f64,
        /// Remaining rotation to the target, rad.
        rotation_error_rad: f64,
        /// Iterations run.
        iterations: usize,
    },
}

fn dh_transform(row: &DhRow, q: f64) -> Isometry3<f64> {
    let (s, c) = q.sin_cos();
    let translation = Translation3::new(row.a * c, row.a * s, row.d);
    let rotation = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), q)
        * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), row.alpha);
    Isometry3::from_parts(translation, rotation)
}

/// Frames 0 (base) to 7 (flange) in the base frame. Joint i+1 turns about the z axis of
/// frame i.
pub fn link_frames(q: &JointVector) -> [Isometry3<f64>; N_JOINTS + 1] {
    let mut frames = [Isometry3::identity(); N_JOINTS + 1];
    for (i, row) in DH.iter().enumerate() {
        frames[i + 1] = frames[i] * dh_transform(row, q[i]);
    }
    frames
}

/// Flange frame in the base frame.
pub fn forward_kinematics(q: &JointVector) -> Isometry3<f64> {
    link_frames(q)[N_JOINTS]
}

/// Geometric Jacobian of the flange origin, rows `vx vy vz wx wy wz`, base frame.
pub fn jacobian(q: &JointVector) -> Jacobian {
    let frames = link_frames(q);
    let flange = frames[N_JOINTS].translation.vector;
    let mut j = Jacobian::zeros();
    for (i, frame) in frames.iter().take(N_JOINTS).enumerate() {
        let axis = frame.rotation * Vector3::z();
        let lever = flange - frame.translation.vector;
        j.fixed_view_mut::<3, 1>(0, i)
            .copy_from(&axis.cross(&lever));
        j.fixed_view_mut::<3, 1>(3, i).copy_from(&axis);
    }
    j
}

/// Damped least-squares joint velocities for a desired flange twist:
/// `qdot = Jᵀ (J Jᵀ + λ² I)⁻¹ v`.
///
/// The damping trades tracking accuracy for bounded joint speeds near singularities; the
/// result is not clipped to [`JOINT_SPEED_LIMITS_RAD_S`].
pub fn dls_joint_velocities(
    q: &JointVector,
    twist: &Twist,
    lambda: f64,
) -> Result<JointVector, KinematicsError> {
    if !q.iter().all(|x| x.is_finite()) {
        return Err(KinematicsError::NonFiniteInput);
    }
    dls_with_jacobian(&jacobian(q), twist, lambda)
}

/// [`dls_joint_velocities`] with a given Jacobian (rows `vx vy vz wx wy wz`), e.g. the one
/// the robot controller measures and reports, rather than this crate's model.
pub fn dls_with_jacobian(
    j: &Jacobian,
    twist: &Twist,
    lambda: f64,
) -> Result<JointVector, KinematicsError> {
    if !(lambda.is_finite() && lambda > 0.0) {
        return Err(KinematicsError::InvalidDamping(lambda));
    }
    if !(j.iter().all(|x| x.is_finite()) && twist.iter().all(|x| x.is_finite())) {
        return Err(KinematicsError::NonFiniteInput);
    }
    let damped = j * j.transpose() + Matrix6::identity() * (lambda * lambda);
    let qdot = damped
        .cholesky()
        .map(|chol| j.transpose() * chol.solve(twist))
        .ok_or(KinematicsError::Singular(lambda))?;
    if qdot.iter().all(|x| x.is_finite()) {
        Ok(qdot)
    } else {
        Err(KinematicsError::Singular(lambda))
    }
}

/// Position and orientation error from `from` to `to` (base frame), as a twist over one unit
/// of time: the translation, then the rotation vector of `to · from⁻¹`.
pub fn pose_error(from: &Isometry3<f64>, to: &Isometry3<f64>) -> Twist {
    let dp = to.translation.vector - from.translation.vector;
    let dr = (to.rotation * from.rotation.inverse()).scaled_axis();
    Twist::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
}

/// Largest joint change per iteration of [`inverse_kinematics`], rad: keeps the linearisation
/// valid far from the target.
const IK_MAX_STEP_RAD: f64 = 0.2;

/// Joint positions that put the flange at `target`, by damped least-squares iterations from
/// `seed`, kept within the joint limits.
///
/// Redundancy is resolved by the seed: the solution is the one the iterations reach from it,
/// so a seed in the wanted arm configuration (elbow up, wrist down, ...) gives a solution in
/// that configuration.
pub fn inverse_kinematics(
    target: &Isometry3<f64>,
    seed: &JointVector,
    lambda: f64,
    max_iterations: usize,
    tolerance: f64,
) -> Result<JointVector, KinematicsError> {
    let limits = JointVector::from(JOINT_LIMITS_RAD);
    let mut q = seed.zip_map(&limits, |qi, lim| qi.clamp(-lim, lim));
    let mut error = pose_error(&forward_kinematics(&q), target);
    for _ in 0..max_iterations {
        if error.norm() <= tolerance {
            return Ok(q);
        }
        let step = dls_joint_velocities(&q, &error, lambda)?;
        let largest = step.amax();
        let scale = if largest > IK_MAX_STEP_RAD {
            IK_MAX_STEP_RAD / largest
        } else {
            1.0
        };
        q = (q + step * scale).zip_map(&limits, |qi, lim| qi.clamp(-lim, lim));
        error = pose_error(&forward_kinematics(&q), target);
    }
    if error.norm() <= tolerance {
        return Ok(q);
    }
    Err(KinematicsError::NoConvergence {
        position_error_m: error.fixed_rows::<3>(0).norm(),
        rotation_error_rad: error.fixed_rows::<3>(3).norm(),
        iterations: max_iterations,
    })
}
