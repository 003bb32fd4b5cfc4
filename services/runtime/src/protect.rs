//! Protective limits, enforced by every plant after its command gate: a contact wrench limit
//! per axis (exceeded: hold still for the rest of the run) and a workspace box the TCP may not
//! leave (a command that would carry it out is clamped to the boundary). The limits come from
//! the robot file ([`shared_types::robot::ProtectiveLimits`]); the decisions are pure
//! functions of the measured state, so the simulated plant and the FRI driver take the same.

use nalgebra::{UnitQuaternion, Vector3};
use shared_types::robot::ProtectiveLimits;
use shared_types::{status, Frame, ProtectiveStop, Wrench, WrenchAxis};

use crate::gate::Admitted;
use crate::plant::twist_in_world;

/// The first wrench component over its limit, if any.
pub fn wrench_breach(wrench: &Wrench, limits: &ProtectiveLimits) -> Option<ProtectiveStop> {
    let bounds = [
        limits.max_force[0],
        limits.max_force[1],
        limits.max_force[2],
        limits.max_torque[0],
        limits.max_torque[1],
        limits.max_torque[2],
    ];
    // NaN compares false: a wrench that is not a number is not a breach here; the plant's
    // own checks refuse it.
    WrenchAxis::ALL
        .into_iter()
        .zip(wrench.components())
        .zip(bounds)
        .find(|((_, value), limit)| value.abs() > *limit)
        .map(|((axis, value), limit)| ProtectiveStop {
            axis: axis as u32,
            value,
            limit,
        })
}

/// The world-frame linear velocity that keeps a TCP at `position` inside the box
/// `[min, max]` after `dt`: each axis that would cross the boundary is slowed to land on it.
/// A TCP already outside may move back in, never further out. Whether anything changed.
pub fn clamp_to_box(
    velocity: &mut Vector3<f64>,
    position: &Vector3<f64>,
    min: &[f64; 3],
    max: &[f64; 3],
    dt: f64,
) -> bool {
    let mut changed = false;
    for i in 0..3 {
        let v = velocity[i];
        let fastest_up = ((max[i] - position[i]) / dt).max(0.0);
        let fastest_down = ((min[i] - position[i]) / dt).min(0.0);
        let clamped = v.clamp(fastest_down, fastest_up);
        if clamped != v {
            velocity[i] = clamped;
            changed = true;
        }
    }
    changed
}

/// The protective limits of one plant, with what they did so far.
#[derive(Debug, Clone)]
pub struct Protection {
    limits: ProtectiveLimits,
    stop: Option<ProtectiveStop>,
    /// Commands clamped to the workspace box.
    pub workspace_clamped: u64,
}

impl Protection {
    /// Limits with nothing done yet.
    pub fn new(limits: ProtectiveLimits) -> Self {
        Self {
            limits,
            stop: None,
            workspace_clamped: 0,
        }
    }

    /// The limits enforced.
    pub fn limits(&self) -> &ProtectiveLimits {
        &self.limits
    }

    /// The protective stop in force, if one happened (it lasts for the rest of the run).
    pub fn stop(&self) -> Option<ProtectiveStop> {
        self.stop
    }

    /// Checks the wrench measured this cycle; the stop it causes, the first time only.
    pub fn check_wrench(&mut self, wrench: &Wrench) -> Option<ProtectiveStop> {
        if self.stop.is_some() {
            return None;
        }
        self.stop = wrench_breach(wrench, &self.limits);
        if let Some(stop) = self.stop {
            tracing::error!("protective stop: {stop}; holding still");
        }
        self.stop
    }

    /// Applies the limits to the gate's decision for a TCP at `position` (world) turned by
    /// `orientation`, for a step of `dt`: a hold once stopped; otherwise the motion, in the
    /// world frame, clamped to the workspace box.
    pub fn admit(
        &mut self,
        admitted: Admitted,
        position: &Vector3<f64>,
        orientation: &UnitQuaternion<f64>,
        dt: f64,
    ) -> Admitted {
        if self.stop.is_some() {
            return Admitted {
                twist: Default::default(),
                frame: Frame::World,
                status: admitted.status | status::HOLDING | status::PROTECTIVE_STOP,
                ..admitted
            };
        }
        let (mut linear, angular) = twist_in_world(&admitted, orientation);
        let l = &self.limits;
        if !clamp_to_box(
            &mut linear,
            position,
            &l.workspace_min,
            &l.workspace_max,
            dt,
        ) {
            return admitted;
        }
        self.workspace_clamped += 1;
        let mut clamped = admitted;
        clamped.twist.linear = linear.into();
        clamped.twist.angular = angular.into();
        clamped.frame = Frame::World;
        clamped.status |= status::WORKSPACE_CLAMPED;
        clamped
    }

    /// The state's report of the limits: the stop's status bit, the stop, the count.
    pub fn report(&self, state: &mut shared_types::RobotState) {
        state.workspace_clamped = self.workspace_clamped;
        if let Some(stop) = self.stop {
            state.protective_stop = stop;
            state.status |= status::PROTECTIVE_STOP;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::plant::idle;
    use shared_types::Twist;

    fn limits() -> ProtectiveLimits {
        ProtectiveLimits {
            max_force: [40.0, 40.0, 60.0],
            max_torque: [5.0, 5.0, 2.0],
            workspace_min: [-0.5, -0.2, 0.0],
            workspace_max: [0.5, 0.2, 0.4],
            max_joint_speed_deg_s: 30.0,
        }
    }

    #[test]
    fn the_first_component_over_its_limit_is_the_breach_and_it_reads_as_a_person_writes_it() {
        let wrench = Wrench {
            force: [10.0, -20.0, -63.2],
            torque: [0.0, 0.0, 2.5],
        };
        let stop = wrench_breach(&wrench, &limits()).unwrap();
        assert_eq!(stop.axis(), Some(WrenchAxis::Fz));
        assert_eq!(stop.to_string(), "|F_z| 63.2 N > 60 N");
        let torque_only = Wrench {
            force: [0.0; 3],
            torque: [0.0, 0.0, -2.5],
        };
        let stop = wrench_breach(&torque_only, &limits()).unwrap();
        assert_eq!(stop.to_string(), "|tau_z| 2.5 N·m > 2 N·m");
        assert_eq!(wrench_breach(&Wrench::default(), &limits()), None);
        let at_the_limit = Wrench {
            force: [40.0, 40.0, 60.0],
            torque: [5.0, 5.0, 2.0],
        };
        assert_eq!(wrench_breach(&at_the_limit, &limits()), None);
    }

    #[test]
    fn a_stop_latches_and_holds_whatever_comes_after() {
        let mut protection = Protection::new(limits());
        let hard = Wrench {
            force: [0.0, 45.0, 0.0],
            torque: [0.0; 3],
        };
        assert!(protection.check_wrench(&hard).is_some());
        // Reported once; in force after the contact is gone.
        assert_eq!(protection.check_wrench(&Wrench::default()), None);
        assert!(protection.stop().is_some());
        let mut moving = idle();
        moving.status = 0;
        moving.twist = Twist {
            linear: [0.0, 0.05, 0.0],
            angular: [0.0, 0.0, 0.1],
        };
        let held = protection.admit(moving, &Vector3::zeros(), &UnitQuaternion::identity(), 1e-3);
        assert_eq!(held.twist, Twist::default());
        assert_eq!(
            held.status,
            status::HOLDING | status::PROTECTIVE_STOP,
            "{held:?}"
        );
        let mut state = shared_types::RobotState::default();
        protection.report(&mut state);
        assert_eq!(state.protective_stop.axis(), Some(WrenchAxis::Fy));
        assert_ne!(state.status & status::PROTECTIVE_STOP, 0);
    }

    #[test]
    fn motion_toward_the_boundary_lands_on_it_and_motion_back_in_is_free() {
        let (min, max) = ([-0.5, -0.2, 0.0], [0.5, 0.2, 0.4]);
        // 1 mm from the +y face at 5 cm/s for 40 ms: stops on the face.
        let mut v = Vector3::new(0.0, 0.05, 0.0);
        assert!(clamp_to_box(
            &mut v,
            &Vector3::new(0.0, 0.199, 0.1),
            &min,
            &max,
            0.04
        ));
        assert!((v.y - 0.025).abs() < 1e-9, "{v:?}");
        // Inside with room to spare: unchanged.
        let mut v = Vector3::new(0.01, -0.05, 0.0);
        assert!(!clamp_to_box(
            &mut v,
            &Vector3::new(0.0, 0.0, 0.1),
            &min,
            &max,
            1e-3
        ));
        // Outside: back in is free, further out is refused.
        let outside = Vector3::new(0.0, 0.25, -0.01);
        let mut back = Vector3::new(0.0, -0.05, 0.02);
        assert!(!clamp_to_box(&mut back, &outside, &min, &max, 1e-3));
        let mut further = Vector3::new(0.0, 0.05, -0.02);
        assert!(clamp_to_box(&mut further, &outside, &min, &max, 1e-3));
        assert_eq!(further, Vector3::zeros());
    }

    #[test]
    fn a_clamped_tool_frame_command_is_given_in_the_world_and_counted() {
        let mut protection = Protection::new(limits());
        let mut command = idle();
        command.status = 0;
        command.frame = Frame::Tool;
        // Tool x is world y when the tool is turned a quarter about z.
        command.twist.linear = [0.05, 0.0, 0.0];
        let quarter =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        let at_the_face = Vector3::new(0.0, 0.2, 0.1);
        let clamped = protection.admit(command, &at_the_face, &quarter, 1e-3);
        assert_eq!(clamped.frame, Frame::World);
        assert!(
            clamped.twist.linear.iter().all(|v| v.abs() < 1e-12),
            "{clamped:?}"
        );
        assert_eq!(clamped.status, status::WORKSPACE_CLAMPED);
        assert_eq!(protection.workspace_clamped, 1);
        // Away from the face the same command passes untouched.
        let free = protection.admit(command, &Vector3::new(0.0, 0.0, 0.1), &quarter, 1e-3);
        assert_eq!(free, command);
    }
}
