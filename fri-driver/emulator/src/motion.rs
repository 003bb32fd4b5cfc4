//! How the emulated arm moves: limit checks on a commanded setpoint, the Cartesian
//! setpoint converted to joints, and a stiff robot following its setpoint.

use nalgebra::Isometry3;

pub(crate) use fri_driver::lwr::pose_error;
use fri_driver::lwr::{
    dls_joint_velocities, forward_kinematics, JointVector, KinematicsError, JOINT_LIMITS_RAD,
    JOINT_SPEED_LIMITS_RAD_S,
};

use super::fallback::FallbackReason;

/// Slack on the speed check. The remote's setpoint travels as f32, so a trajectory planned
/// exactly at the cap arrives up to a few 1e-7 rad over it.
const SPEED_SLACK_RAD: f64 = 1e-6;

/// Newton iterations per cycle in Cartesian mode; the pose moves little in one cycle, so a
/// few iterations converge far below the wire's f32 resolution.
const IK_ITERATIONS: usize = 4;
/// Pose error (m and rad combined) below which the iterations stop.
const IK_TOLERANCE: f64 = 1e-9;

/// The speed caps the KRC enforces, rad/s.
pub(crate) fn speed_caps(scale: f64) -> JointVector {
    JointVector::from(JOINT_SPEED_LIMITS_RAD_S) * scale
}

/// The first joint outside its position limit, as a fallback reason.
pub(crate) fn check_limits(q: &JointVector) -> Result<(), FallbackReason> {
    match q
        .iter()
        .zip(JOINT_LIMITS_RAD)
        .position(|(qi, lim)| qi.abs() > lim)
    {
        Some(i) => Err(FallbackReason::JointLimit {
            joint: i + 1,
            commanded_rad: q[i],
            limit_rad: JOINT_LIMITS_RAD[i],
        }),
        None => Ok(()),
    }
}

/// Checks a commanded joint setpoint against the limits, and the step from the previous
/// setpoint against the speed caps over one cycle.
pub(crate) fn check_joint_command(
    target: &JointVector,
    previous: &JointVector,
    caps: &JointVector,
    cycle_s: f64,
) -> Result<(), FallbackReason> {
    check_limits(target)?;
    for i in 0..target.len() {
        let step = (target[i] - previous[i]).abs();
        if step > caps[i] * cycle_s + SPEED_SLACK_RAD {
            return Err(FallbackReason::JointSpeed {
                joint: i + 1,
                speed_rad_s: step / cycle_s,
                cap_rad_s: caps[i],
            });
        }
    }
    Ok(())
}

/// Moves from `from` towards `to`, scaling the whole step so that no joint moves more than
/// `max_step`. Scaling all joints alike keeps the direction, hence the Cartesian path.
pub(crate) fn limit_step(
    from: &JointVector,
    to: &JointVector,
    max_step: &JointVector,
) -> JointVector {
    let delta = to - from;
    let scale = delta
        .iter()
        .zip(max_step.iter())
        .filter(|(d, _)| d.abs() > 0.0)
        .map(|(d, m)| (m / d.abs()).min(1.0))
        .fold(1.0, f64::min);
    from + delta * scale
}

/// The next joint setpoint towards a Cartesian target, within `max_step` per joint.
pub(crate) fn cartesian_setpoint(
    q: &JointVector,
    target: &Isometry3<f64>,
    lambda: f64,
    max_step: &JointVector,
) -> Result<JointVector, KinematicsError> {
    let mut goal = *q;
    for _ in 0..IK_ITERATIONS {
        let error = pose_error(&forward_kinematics(&goal), target);
        if error.norm() < IK_TOLERANCE {
            break;
        }
        goal += dls_joint_velocities(&goal, &error, lambda)?;
    }
    Ok(limit_step(q, &goal, max_step))
}

/// Where a stiff robot at `q` is after `dt_s` of following `setpoint` at most at `caps`.
pub(crate) fn follow(
    q: &JointVector,
    setpoint: &JointVector,
    caps: &JointVector,
    dt_s: f64,
) -> JointVector {
    JointVector::from_fn(|i, _| {
        let reach = caps[i] * dt_s;
        q[i] + (setpoint[i] - q[i]).clamp(-reach, reach)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limit_step_keeps_direction() {
        let from = JointVector::zeros();
        let to = JointVector::from([1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let max = JointVector::repeat(0.1);
        let next = limit_step(&from, &to, &max);
        assert!((next[0] - 0.1).abs() < 1e-12);
        assert!((next[1] - 0.05).abs() < 1e-12);
    }

    #[test]
    fn speed_check_names_the_fast_joint() {
        let caps = speed_caps(1.0);
        let prev = JointVector::zeros();
        let mut target = prev;
        target[4] = caps[4] * 0.001 * 1.5;
        let err = check_joint_command(&target, &prev, &caps, 0.001);
        assert!(matches!(
            err,
            Err(FallbackReason::JointSpeed { joint: 5, .. })
        ));
    }
}
