//! The stack's messages as the standard ROS 2 ones, with their frames and stamps. Pure
//! functions: the bridge publishes what they return, the rosbag2 export writes it.

use shared_types::describe::JOINTS7;
use shared_types::{Frame, JointState, ObjectPoses, RobotState, TwistCommand};

use crate::standard::{
    self, Header, PoseStamped, TfMessage, Time, TransformStamped, TwistStamped, WrenchStamped,
};

/// The tf frame names of one stack. `world` is shared by every stack on the network; the
/// tool and the objects carry the stack's prefix, so that two stacks never move each other's
/// frames.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Frames {
    /// The fixed world frame.
    pub world: String,
    /// The tool frame (the TCP).
    pub tool: String,
    /// One frame per scene object, in scene order.
    pub objects: Vec<String>,
}

impl Frames {
    /// The frames of a stack whose namespace is `namespace` (`/pushstack` gives
    /// `pushstack/tool`), with the scene's object names.
    pub fn new(namespace: &str, objects: &[String]) -> Self {
        let prefix = namespace.trim_matches('/');
        let frame = |leaf: &str| {
            if prefix.is_empty() {
                leaf.to_string()
            } else {
                format!("{prefix}/{leaf}")
            }
        };
        Self {
            world: "world".into(),
            tool: frame("tool"),
            objects: objects.iter().map(|name| frame(name)).collect(),
        }
    }

    /// The frame a [`Frame`] code names (the world frame for an unknown code, which the
    /// plant's gate never lets through to a state).
    pub fn of(&self, code: u32) -> &str {
        match Frame::try_from(code) {
            Ok(Frame::Tool) => &self.tool,
            Ok(Frame::World) | Err(_) => &self.world,
        }
    }
}

/// Maps plant time onto the wall clock, as ROS 2 stamps are: anchored at the first state
/// seen, so that stamps keep the plant's spacing (in lockstep its time runs at its own
/// pace) and every topic of one cycle carries the same stamp.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StampClock {
    /// Wall-clock ns at plant time 0.
    epoch_ns: Option<i128>,
}

impl StampClock {
    /// Anchor the clock, once: plant time `plant_ns` was wall time `wall_ns`.
    pub fn anchor(&mut self, plant_ns: u64, wall_ns: u64) {
        if self.epoch_ns.is_none() {
            self.epoch_ns = Some(wall_ns as i128 - plant_ns as i128);
        }
    }

    /// Whether it has been anchored.
    pub fn anchored(&self) -> bool {
        self.epoch_ns.is_some()
    }

    /// The stamp of plant time `plant_ns` (unanchored: plant time itself).
    pub fn at(&self, plant_ns: u64) -> Time {
        let ns = self.epoch_ns.unwrap_or(0) + plant_ns as i128;
        Time::from_nanos(ns.max(0) as u64)
    }
}

fn header(stamp: Time, frame: &str) -> Header {
    Header {
        stamp,
        frame_id: frame.to_string(),
    }
}

/// The measured wrench, in the frame it was measured in.
pub fn wrench(state: &RobotState, stamp: Time, frames: &Frames) -> WrenchStamped {
    WrenchStamped {
        header: header(stamp, frames.of(state.wrench_frame)),
        wrench: (&state.wrench).into(),
    }
}

/// The TCP pose in the world frame.
pub fn tcp_pose(state: &RobotState, stamp: Time, frames: &Frames) -> PoseStamped {
    PoseStamped {
        header: header(stamp, &frames.world),
        pose: (&state.tcp_pose).into(),
    }
}

/// The commanded twist, in its frame.
pub fn twist_command(command: &TwistCommand, stamp: Time, frames: &Frames) -> TwistStamped {
    TwistStamped {
        header: header(stamp, frames.of(command.frame)),
        twist: (&command.twist).into(),
    }
}

/// The tool's frame and, when the plant knows them, each object's, all in the world frame.
pub fn transforms(
    state: &RobotState,
    objects: Option<&ObjectPoses>,
    stamp: Time,
    frames: &Frames,
) -> TfMessage {
    let place = |child: &str, pose: &shared_types::Pose| TransformStamped {
        header: header(stamp, &frames.world),
        child_frame_id: child.to_string(),
        transform: pose.into(),
    };
    let mut transforms = vec![place(&frames.tool, &state.tcp_pose)];
    if let Some(objects) = objects {
        let count = (objects.count as usize).min(objects.poses.len());
        for (pose, name) in objects.poses[..count].iter().zip(&frames.objects) {
            transforms.push(place(name, pose));
        }
    }
    TfMessage { transforms }
}

/// The arm's joints as `sensor_msgs/msg/JointState`: the measured positions and torques under
/// KUKA's axis names (the velocities are not measured, so the list is empty, as the message
/// allows).
pub fn joint_state(joints: &JointState, stamp: Time) -> standard::JointState {
    standard::JointState {
        header: header(stamp, ""),
        name: JOINTS7.names.iter().map(|n| n.to_string()).collect(),
        position: joints.position.to_vec(),
        velocity: Vec::new(),
        effort: joints.torque.to_vec(),
    }
}
