//! What every plant shares, simulated (`sim-plant`) or real (`fri-driver`): the shape of its
//! process loop, the robot state it publishes each cycle, the last state it leaves behind,
//! and how it reports the command gate's decisions.
//!
//! A plant is set up by its own constructor (it opens its ports, builds its world or binds
//! its link), then [`run`] drives it: [`PlantLoop::cycle`] until it returns an exit, then
//! [`PlantLoop::shutdown`], which publishes [`last_held`] and writes what the plant logs.

use std::time::{Duration, Instant};

use anyhow::Result;
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use shared_types::{
    status, Frame, ObjectPoses, Pose, RobotState, Twist, TwistCommand, Wrench, MAX_OBJECTS,
};

use crate::gate::{Admitted, CommandGate};
use crate::protect::Protection;

/// A plant process after its set-up.
pub trait PlantLoop {
    /// Why the loop ended.
    type Exit;
    /// What a run reports.
    type Summary;

    /// One pass of the loop: sense or receive, publish the state, take the newest command
    /// through the gate, act on it. `Ok(Some(exit))` ends the loop; an error ends the run at
    /// once, without [`PlantLoop::shutdown`].
    fn cycle(&mut self) -> Result<Option<Self::Exit>>;

    /// After the loop: the last state, held still, then the logs and the summary.
    fn shutdown(self, exit: Self::Exit) -> Result<Self::Summary>;
}

/// Runs a plant that is set up: cycles until it exits, then shuts it down.
pub fn run<P: PlantLoop>(mut plant: P) -> Result<P::Summary> {
    let exit = loop {
        if let Some(exit) = plant.cycle()? {
            break exit;
        }
    };
    plant.shutdown(exit)
}

/// The hold a plant applies before any command decision, and while it commands nothing.
pub fn idle() -> Admitted {
    Admitted {
        twist: Twist::default(),
        frame: Frame::World,
        status: status::HOLDING,
        command_seq: None,
    }
}

/// A pose message.
pub fn pose(iso: &Isometry3<f64>) -> Pose {
    let q = iso.rotation.quaternion();
    Pose {
        position: iso.translation.vector.into(),
        orientation: [q.i, q.j, q.k, q.w],
    }
}

/// The ground truth of one cycle: the first [`MAX_OBJECTS`] poses.
pub fn object_poses(
    seq: u64,
    stamp_ns: u64,
    poses: impl IntoIterator<Item = Isometry3<f64>>,
) -> ObjectPoses {
    let mut truth = ObjectPoses {
        seq,
        stamp_ns,
        ..Default::default()
    };
    for (slot, iso) in truth.poses.iter_mut().zip(poses).take(MAX_OBJECTS) {
        *slot = pose(&iso);
        truth.count += 1;
    }
    truth
}

/// What a plant knows of its tool in one cycle, in the stack's frames.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// TCP in the world.
    pub tcp: Isometry3<f64>,
    /// TCP linear velocity in the world, m/s.
    pub linear: Vector3<f64>,
    /// TCP angular velocity in the world, rad/s.
    pub angular: Vector3<f64>,
    /// Force on the tool, tool frame, N.
    pub force: Vector3<f64>,
    /// Torque on the tool, tool frame, N·m.
    pub torque: Vector3<f64>,
}

/// The robot state of cycle `seq`. `last` is the decision applied during the previous cycle
/// (the gate's, after the protective limits); `kind` the status bits that say what the plant
/// is ([`status::SIMULATED`] or none).
/// `sent_ns` is left 0 for the plant to stamp right before publishing, if it does.
pub fn robot_state(
    seq: u64,
    stamp_ns: u64,
    reading: &Reading,
    last: &Admitted,
    gate: &CommandGate,
    protection: &Protection,
    kind: u32,
) -> RobotState {
    let mut state = RobotState {
        seq,
        stamp_ns,
        tcp_pose: pose(&reading.tcp),
        tcp_twist: Twist {
            linear: reading.linear.into(),
            angular: reading.angular.into(),
        },
        wrench: Wrench {
            force: reading.force.into(),
            torque: reading.torque.into(),
        },
        wrench_frame: Frame::Tool as u32,
        status: last.status | kind,
        applied_command_seq: last.command_seq.unwrap_or(u64::MAX),
        commands_missed: gate.missed,
        commands_clamped: gate.clamped,
        commands_rejected: gate.rejected,
        workspace_clamped: 0,
        protective_stop: Default::default(),
        sent_ns: 0,
    };
    protection.report(&mut state);
    state
}

/// The last state a plant publishes: `state` held and flagged [`status::SHUTTING_DOWN`], so
/// that every subscriber knows the plant is gone and nothing moves any more. What the plant
/// is ([`status::SIMULATED`]) and a protective stop (latched) stay; the decision bits give way
/// to the hold.
pub fn last_held(state: RobotState) -> RobotState {
    let kept = state.status & (status::SIMULATED | status::PROTECTIVE_STOP);
    RobotState {
        status: status::HOLDING | status::SHUTTING_DOWN | kept,
        sent_ns: 0,
        ..state
    }
}

/// The admitted twist in the world frame: a tool-frame twist is turned by the TCP's
/// orientation in the world.
pub fn twist_in_world(
    admitted: &Admitted,
    tcp_in_world: &UnitQuaternion<f64>,
) -> (Vector3<f64>, Vector3<f64>) {
    let linear = Vector3::from(admitted.twist.linear);
    let angular = Vector3::from(admitted.twist.angular);
    match admitted.frame {
        Frame::World => (linear, angular),
        Frame::Tool => (tcp_in_world * linear, tcp_in_world * angular),
    }
}

/// Shortest interval between two reports of a stale controller.
const STALE_REPORT_INTERVAL: Duration = Duration::from_secs(1);

/// The gate with its log: a rejected command is reported once, a controller that falls
/// silent at most once a second (on a loaded machine the controller is late now and then,
/// and every held cycle is counted in the state anyway).
#[derive(Debug, Clone, Default)]
pub struct GateReports {
    reported_rejection: bool,
    was_stale: bool,
    last_stale_report: Option<Instant>,
}

impl GateReports {
    /// Passes `newest` through `gate` for cycle `seq`, and says so when holding starts.
    pub fn admit(
        &mut self,
        gate: &mut CommandGate,
        newest: Option<&TwistCommand>,
        seq: u64,
    ) -> Admitted {
        let admitted = gate.admit(newest, seq);
        if admitted.status & status::COMMAND_REJECTED != 0 && !self.reported_rejection {
            self.reported_rejection = true;
            if let Some(why) = gate.first_rejection {
                tracing::error!("rejected a twist command ({why}); holding still");
            }
        }
        let stale = admitted.status & status::COMMAND_STALE != 0;
        if stale
            && !self.was_stale
            && self
                .last_stale_report
                .is_none_or(|t| t.elapsed() >= STALE_REPORT_INTERVAL)
        {
            self.last_stale_report = Some(Instant::now());
            tracing::warn!(
                seq,
                missed = gate.missed,
                "no fresh twist command; holding still"
            );
        }
        self.was_stale = stale;
        admitted
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gate::GateLimits;

    fn gate() -> CommandGate {
        CommandGate::new(GateLimits {
            stale_cycles: 2,
            max_linear: 0.1,
            max_angular: 0.5,
        })
    }

    fn unlimited() -> Protection {
        Protection::new(Default::default())
    }

    fn reading() -> Reading {
        Reading {
            tcp: Isometry3::new(Vector3::new(0.1, 0.2, 0.3), Vector3::z() * 0.5),
            linear: Vector3::new(0.01, 0.0, 0.0),
            angular: Vector3::new(0.0, 0.0, 0.2),
            force: Vector3::new(1.0, 2.0, 3.0),
            torque: Vector3::new(0.0, 0.0, -0.4),
        }
    }

    #[test]
    fn the_state_carries_the_reading_the_decision_and_the_gate_counts() {
        let mut gate = gate();
        let command = TwistCommand {
            seq: 4,
            answers_state: 6,
            twist: Twist {
                linear: [0.5, 0.0, 0.0],
                angular: [0.0; 3],
            },
            frame: Frame::World as u32,
            ..Default::default()
        };
        let last = gate.admit(Some(&command), 6);
        assert_eq!(gate.clamped, 1);
        let state = robot_state(
            7,
            7_000,
            &reading(),
            &last,
            &gate,
            &unlimited(),
            status::SIMULATED,
        );
        assert_eq!((state.seq, state.stamp_ns), (7, 7_000));
        assert_eq!(state.tcp_pose.position, [0.1, 0.2, 0.3]);
        let [x, y, z, w] = state.tcp_pose.orientation;
        let half = 0.25_f64;
        assert!((z - half.sin()).abs() < 1e-12 && (w - half.cos()).abs() < 1e-12);
        assert_eq!((x, y), (0.0, 0.0));
        assert_eq!(state.tcp_twist.angular, [0.0, 0.0, 0.2]);
        assert_eq!(state.wrench.force, [1.0, 2.0, 3.0]);
        assert_eq!(state.wrench_frame, Frame::Tool as u32);
        assert_eq!(state.status, status::COMMAND_CLAMPED | status::SIMULATED);
        assert_eq!(state.applied_command_seq, 4);
        assert_eq!(state.commands_clamped, 1);
        // No decision yet: no command applied.
        let first = robot_state(0, 0, &reading(), &idle(), &gate, &unlimited(), 0);
        assert_eq!(first.applied_command_seq, u64::MAX);
        assert_eq!(first.status, status::HOLDING);
    }

    #[test]
    fn the_last_state_is_held_and_says_so_keeping_what_the_plant_is() {
        let mut state = robot_state(
            9,
            9,
            &reading(),
            &idle(),
            &gate(),
            &unlimited(),
            status::SIMULATED,
        );
        state.status |= status::COMMAND_STALE;
        state.sent_ns = 12;
        let last = last_held(state);
        assert_eq!(
            last.status,
            status::HOLDING | status::SHUTTING_DOWN | status::SIMULATED
        );
        assert_eq!(last.sent_ns, 0);
        assert_eq!((last.seq, last.tcp_pose), (state.seq, state.tcp_pose));
        let real = last_held(robot_state(
            9,
            9,
            &reading(),
            &idle(),
            &gate(),
            &unlimited(),
            0,
        ));
        assert_eq!(real.status, status::HOLDING | status::SHUTTING_DOWN);
        // A protective stop is latched: the last state still says so.
        state.status |= status::PROTECTIVE_STOP;
        assert_ne!(last_held(state).status & status::PROTECTIVE_STOP, 0);
    }

    #[test]
    fn a_tool_twist_is_turned_into_the_world_by_the_tcp_orientation() {
        let quarter =
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
        let mut admitted = idle();
        admitted.twist.linear = [1.0, 0.0, 0.0];
        admitted.twist.angular = [0.0, 0.0, 0.3];
        let (linear, angular) = twist_in_world(&admitted, &quarter);
        assert_eq!((linear, angular), (Vector3::x(), Vector3::z() * 0.3));
        admitted.frame = Frame::Tool;
        let (linear, angular) = twist_in_world(&admitted, &quarter);
        assert!((linear - Vector3::y()).norm() < 1e-12, "{linear:?}");
        assert!((angular - Vector3::z() * 0.3).norm() < 1e-12);
    }

    #[test]
    fn the_ground_truth_keeps_at_most_max_objects() {
        let poses = (0..MAX_OBJECTS + 3).map(|i| Isometry3::translation(i as f64, 0.0, 0.0));
        let truth = object_poses(3, 30, poses);
        assert_eq!((truth.seq, truth.stamp_ns), (3, 30));
        assert_eq!(truth.count as usize, MAX_OBJECTS);
        assert_eq!(
            truth.poses[MAX_OBJECTS - 1].position[0],
            (MAX_OBJECTS - 1) as f64
        );
        assert_eq!(object_poses(0, 0, []).count, 0);
    }

    /// A plant that exits on its third cycle and reports how many it ran.
    struct Counting {
        cycles: u32,
        fail_at: Option<u32>,
    }

    impl PlantLoop for Counting {
        type Exit = &'static str;
        type Summary = (u32, &'static str);
        fn cycle(&mut self) -> Result<Option<&'static str>> {
            self.cycles += 1;
            if self.fail_at == Some(self.cycles) {
                anyhow::bail!("cycle {} failed", self.cycles);
            }
            Ok((self.cycles == 3).then_some("done"))
        }
        fn shutdown(self, exit: &'static str) -> Result<(u32, &'static str)> {
            Ok((self.cycles, exit))
        }
    }

    #[test]
    fn run_cycles_until_the_exit_then_shuts_down_and_an_error_skips_the_shutdown() {
        let plant = Counting {
            cycles: 0,
            fail_at: None,
        };
        assert_eq!(run(plant).unwrap(), (3, "done"));
        let failing = Counting {
            cycles: 0,
            fail_at: Some(2),
        };
        assert_eq!(run(failing).unwrap_err().to_string(), "cycle 2 failed");
    }
}
