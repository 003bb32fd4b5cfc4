//! The ROS 2 topic table: every topic the bridge publishes or hears and the rosbag2 export
//! writes, with its type, its QoS and its rate. The bridge, the export and the README's table
//! all read it.

use shared_types::describe::Described;
use shared_types::{ActionCommand, ActionStatus, LinkDiagnostics, RobotState, TwistCommand};

use crate::own;
use crate::standard::{
    Empty, JointState, PoseStamped, RosMessage, TfMessage, TwistStamped, WrenchStamped,
};

/// How a topic is delivered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Qos {
    /// A cyclic stream: reliable, volatile, keep the last 10. Reliable so that every
    /// subscriber matches (a best-effort subscriber, RViz's sensor-data profile, matches a
    /// reliable writer; the reverse does not); keep-last so that a slow reader never holds
    /// the writer back.
    Stream,
    /// Events a late subscriber still wants (action reports): reliable, transient local,
    /// keep the last 100.
    Events,
    /// `/tf`, as tf2 expects it: reliable, volatile, keep the last 100.
    Tf,
    /// Requests to the stack: reliable, volatile, keep the last 10.
    Request,
}

impl Qos {
    /// As the README and `ros2 topic info -v` say it.
    pub fn describe(self) -> &'static str {
        match self {
            Qos::Stream => "reliable, volatile, keep last 10",
            Qos::Events => "reliable, transient local, keep last 100",
            Qos::Tf => "reliable, volatile, keep last 100",
            Qos::Request => "reliable, volatile, keep last 10",
        }
    }

    /// (reliable, transient local, depth): what rosbag2 records as the offered profile.
    pub fn parts(self) -> (bool, bool, u32) {
        match self {
            Qos::Stream | Qos::Request => (true, false, 10),
            Qos::Events => (true, true, 100),
            Qos::Tf => (true, false, 100),
        }
    }
}

/// How often a topic carries a message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rate {
    /// One per plant cycle, decimated to the configured rate.
    Decimated,
    /// One per message of the stack (actions and their reports).
    EveryMessage,
    /// Whenever a ROS 2 node sends one.
    OnRequest,
}

impl Rate {
    /// As the README says it.
    pub fn describe(self) -> &'static str {
        match self {
            Rate::Decimated => "per cycle, decimated (`ros2.rate_hz`)",
            Rate::EveryMessage => "per message",
            Rate::OnRequest => "inbound",
        }
    }
}

/// Which way a topic goes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Direction {
    /// The stack publishes it.
    Out,
    /// The stack subscribes to it.
    In,
}

/// The ROS 2 topics of one stack.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RosTopic {
    /// The measured wrench, `geometry_msgs/msg/WrenchStamped` in the sensor's frame.
    Wrench,
    /// The TCP pose, `geometry_msgs/msg/PoseStamped` in the world frame.
    TcpPose,
    /// The commanded twist, `geometry_msgs/msg/TwistStamped` in its frame.
    TwistCommand,
    /// The tool and the objects, on `/tf`.
    Tf,
    /// The whole robot state, `pushstack_msgs/msg/RobotState`.
    RobotState,
    /// The whole twist command, `pushstack_msgs/msg/TwistCommand`.
    TwistCommandFull,
    /// The actions sent, `pushstack_msgs/msg/ActionCommand`.
    ActionCommand,
    /// The action reports, `pushstack_msgs/msg/ActionStatus`.
    ActionStatus,
    /// The robot link's health, `pushstack_msgs/msg/LinkDiagnostics` (FRI only).
    LinkDiagnostics,
    /// The arm's joints, `sensor_msgs/msg/JointState` (FRI only).
    JointStates,
    /// Hold the robot and end the task: `std_msgs/msg/Empty`.
    Stop,
    /// Start the waiting task, where the robot file allows it: `std_msgs/msg/Empty`.
    Start,
}

impl RosTopic {
    /// Every topic, in the README's order.
    pub const ALL: [RosTopic; 12] = [
        RosTopic::Wrench,
        RosTopic::TcpPose,
        RosTopic::TwistCommand,
        RosTopic::Tf,
        RosTopic::RobotState,
        RosTopic::TwistCommandFull,
        RosTopic::ActionCommand,
        RosTopic::ActionStatus,
        RosTopic::LinkDiagnostics,
        RosTopic::JointStates,
        RosTopic::Stop,
        RosTopic::Start,
    ];

    /// The name within the stack's namespace, or the absolute name (`/tf`).
    pub fn leaf(self) -> &'static str {
        match self {
            RosTopic::Wrench => "wrench",
            RosTopic::TcpPose => "tcp_pose",
            RosTopic::TwistCommand => "twist_command",
            RosTopic::Tf => "/tf",
            RosTopic::RobotState => "robot_state",
            RosTopic::TwistCommandFull => "twist_command/full",
            RosTopic::ActionCommand => "action_command",
            RosTopic::ActionStatus => "action_status",
            RosTopic::LinkDiagnostics => "link_diagnostics",
            RosTopic::JointStates => "joint_states",
            RosTopic::Stop => "stop",
            RosTopic::Start => "start",
        }
    }

    /// The topic's full ROS 2 name under `namespace` (`/pushstack`).
    pub fn name(self, namespace: &str) -> String {
        let leaf = self.leaf();
        if leaf.starts_with('/') {
            leaf.to_string()
        } else {
            format!("{}/{leaf}", namespace.trim_end_matches('/'))
        }
    }

    /// The full type name.
    pub fn type_name(self) -> String {
        match self {
            RosTopic::Wrench => WrenchStamped::TYPE.into(),
            RosTopic::TcpPose => PoseStamped::TYPE.into(),
            RosTopic::TwistCommand => TwistStamped::TYPE.into(),
            RosTopic::Tf => TfMessage::TYPE.into(),
            RosTopic::RobotState => own::type_name(RobotState::RECORD),
            RosTopic::TwistCommandFull => own::type_name(TwistCommand::RECORD),
            RosTopic::ActionCommand => own::type_name(ActionCommand::RECORD),
            RosTopic::ActionStatus => own::type_name(ActionStatus::RECORD),
            RosTopic::LinkDiagnostics => own::type_name(LinkDiagnostics::RECORD),
            RosTopic::JointStates => JointState::TYPE.into(),
            RosTopic::Stop | RosTopic::Start => Empty::type_name(),
        }
    }

    /// How it is delivered.
    pub fn qos(self) -> Qos {
        match self {
            RosTopic::Tf => Qos::Tf,
            RosTopic::ActionCommand | RosTopic::ActionStatus => Qos::Events,
            RosTopic::Stop | RosTopic::Start => Qos::Request,
            _ => Qos::Stream,
        }
    }

    /// How often.
    pub fn rate(self) -> Rate {
        match self {
            RosTopic::ActionCommand | RosTopic::ActionStatus => Rate::EveryMessage,
            RosTopic::Stop | RosTopic::Start => Rate::OnRequest,
            _ => Rate::Decimated,
        }
    }

    /// Which way.
    pub fn direction(self) -> Direction {
        match self {
            RosTopic::Stop | RosTopic::Start => Direction::In,
            _ => Direction::Out,
        }
    }

    /// What it carries, for the README.
    pub fn about(self) -> &'static str {
        match self {
            RosTopic::Wrench => "measured wrench on the tool, in the sensor's frame",
            RosTopic::TcpPose => "TCP pose in `world`",
            RosTopic::TwistCommand => "the controller's twist command, in its frame",
            RosTopic::Tf => "`world` → tool, `world` → each object (simulated plant)",
            RosTopic::RobotState => {
                "every field of the plant's state (sequence numbers, counters, flags)"
            }
            RosTopic::TwistCommandFull => "every field of the twist command",
            RosTopic::ActionCommand => "each action the supervisor sends",
            RosTopic::ActionStatus => "each action's start and end, with its reason",
            RosTopic::LinkDiagnostics => "FRI link health (FRI plant only)",
            RosTopic::JointStates => {
                "measured joint positions (rad) and torques (N·m), `a1`..`a7` (FRI plant only)"
            }
            RosTopic::Stop => "any message holds the robot and ends the task",
            RosTopic::Start => {
                "starts the waiting task, only with `ros2.start_from_ros2` (else not heard)"
            }
        }
    }
}

/// The topic table as the README shows it, for the namespace `namespace`.
pub fn markdown_table(namespace: &str) -> String {
    let mut text =
        String::from("| topic | type | way | rate | QoS | carries |\n|---|---|---|---|---|---|\n");
    for topic in RosTopic::ALL {
        let way = match topic.direction() {
            Direction::Out => "out",
            Direction::In => "in",
        };
        text.push_str(&format!(
            "| `{}` | `{}` | {way} | {} | {} | {} |\n",
            topic.name(namespace),
            topic.type_name(),
            topic.rate().describe(),
            topic.qos().describe(),
            topic.about()
        ));
    }
    text
}
