//! The recorded topics: one MCAP channel per stack topic.

use shared_types::describe::{Described, Fields, Record};
use shared_types::{
    ActionCommand, ActionStatus, JointState, LinkDiagnostics, ObjectPoses, RobotState, Topics,
    TwistCommand,
};

/// One recorded topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Channel {
    /// [`RobotState`], one per plant cycle.
    RobotState,
    /// [`TwistCommand`], one per answered state.
    TwistCommand,
    /// [`ActionCommand`], one per action.
    ActionCommand,
    /// [`ActionStatus`], one when an action starts and one when it ends.
    ActionStatus,
    /// [`ObjectPoses`], ground truth of a simulated plant, one per cycle.
    ObjectPoses,
    /// [`LinkDiagnostics`], from a hardware driver, one per cycle.
    LinkDiagnostics,
    /// [`JointState`], from a hardware driver, one per cycle.
    JointState,
}

impl Channel {
    /// Every channel, in the order the recording declares them.
    pub const ALL: [Channel; 7] = [
        Channel::RobotState,
        Channel::TwistCommand,
        Channel::ActionCommand,
        Channel::ActionStatus,
        Channel::ObjectPoses,
        Channel::LinkDiagnostics,
        Channel::JointState,
    ];

    /// The topic's last path element (`robot_state`, ...): names the CSV files.
    pub fn leaf(self) -> &'static str {
        match self {
            Channel::RobotState => "robot_state",
            Channel::TwistCommand => "twist_command",
            Channel::ActionCommand => "action_command",
            Channel::ActionStatus => "action_status",
            Channel::ObjectPoses => "object_poses",
            Channel::LinkDiagnostics => "link_diagnostics",
            Channel::JointState => "joint_state",
        }
    }

    /// How the stack buffers the topic: a cyclic stream or ordered events.
    pub fn kind(self) -> runtime::ipc::TopicKind {
        use runtime::ipc::TopicKind;
        match self {
            Channel::ActionCommand | Channel::ActionStatus => TopicKind::Ordered,
            _ => TopicKind::Cyclic,
        }
    }

    /// The stack topic of this channel in `topics` (the iceoryx2 service's name).
    pub fn topic(self, topics: &Topics) -> String {
        match self {
            Channel::RobotState => topics.robot_state(),
            Channel::TwistCommand => topics.twist_command(),
            Channel::ActionCommand => topics.action_command(),
            Channel::ActionStatus => topics.action_status(),
            Channel::ObjectPoses => topics.object_poses(),
            Channel::LinkDiagnostics => topics.link_diagnostics(),
            Channel::JointState => topics.joint_state(),
        }
    }

    /// The MCAP schema name: the message's versioned iceoryx2 type name, so that a reader
    /// can tell which layout revision a recording holds.
    pub fn schema_name(self) -> &'static str {
        use iceoryx2::prelude::ZeroCopySend;
        // SAFETY: `type_name` only returns the static name given by `#[type_name]`.
        unsafe {
            match self {
                Channel::RobotState => shared_types::RobotState::type_name(),
                Channel::TwistCommand => shared_types::TwistCommand::type_name(),
                Channel::ActionCommand => shared_types::ActionCommand::type_name(),
                Channel::ActionStatus => shared_types::ActionStatus::type_name(),
                Channel::ObjectPoses => shared_types::ObjectPoses::type_name(),
                Channel::LinkDiagnostics => shared_types::LinkDiagnostics::type_name(),
                Channel::JointState => shared_types::JointState::type_name(),
            }
        }
    }

    /// The description of the channel's message: every form of it is walked from this.
    pub fn record(self) -> &'static Record {
        match self {
            Channel::RobotState => RobotState::RECORD,
            Channel::TwistCommand => TwistCommand::RECORD,
            Channel::ActionCommand => ActionCommand::RECORD,
            Channel::ActionStatus => ActionStatus::RECORD,
            Channel::ObjectPoses => ObjectPoses::RECORD,
            Channel::LinkDiagnostics => LinkDiagnostics::RECORD,
            Channel::JointState => JointState::RECORD,
        }
    }

    /// The channel whose schema is named `name`, if any.
    pub fn from_schema_name(name: &str) -> Option<Channel> {
        Channel::ALL.into_iter().find(|c| c.schema_name() == name)
    }
}

/// One received message, tagged by its channel.
///
/// Ground truth makes this as large as [`ObjectPoses`]; boxing it instead would allocate on
/// the reading thread for every sample, and the batches that hold samples are allocated once
/// and reused.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Sample {
    State(RobotState),
    Command(TwistCommand),
    Action(ActionCommand),
    Status(ActionStatus),
    Objects(ObjectPoses),
    Link(LinkDiagnostics),
    Joints(JointState),
}

impl Sample {
    pub(crate) fn channel(&self) -> Channel {
        match self {
            Sample::State(_) => Channel::RobotState,
            Sample::Command(_) => Channel::TwistCommand,
            Sample::Action(_) => Channel::ActionCommand,
            Sample::Status(_) => Channel::ActionStatus,
            Sample::Objects(_) => Channel::ObjectPoses,
            Sample::Link(_) => Channel::LinkDiagnostics,
            Sample::Joints(_) => Channel::JointState,
        }
    }

    /// The message, as its description's values.
    pub(crate) fn message(&self) -> &dyn Fields {
        match self {
            Sample::State(m) => m,
            Sample::Command(m) => m,
            Sample::Action(m) => m,
            Sample::Status(m) => m,
            Sample::Objects(m) => m,
            Sample::Link(m) => m,
            Sample::Joints(m) => m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use iceoryx2::prelude::ZeroCopySend;

    #[test]
    fn schema_names_are_the_message_type_names() {
        // SAFETY: type_name only returns a static string.
        let names = unsafe {
            [
                RobotState::type_name(),
                TwistCommand::type_name(),
                ActionCommand::type_name(),
                ActionStatus::type_name(),
                ObjectPoses::type_name(),
                LinkDiagnostics::type_name(),
                JointState::type_name(),
            ]
        };
        // A layout bump must come with a schema update here and in `schema`.
        for (channel, name) in Channel::ALL.into_iter().zip(names) {
            assert_eq!(channel.schema_name(), name);
            assert_eq!(Channel::from_schema_name(name), Some(channel));
        }
    }

    #[test]
    fn channel_topics_are_the_stack_topics() {
        let topics = Topics::new("x");
        assert_eq!(
            Channel::RobotState.topic(&topics),
            "pushstack/x/robot_state"
        );
        for channel in Channel::ALL {
            assert!(channel.topic(&topics).ends_with(channel.leaf()));
            assert!(channel.schema_name().contains(channel.record().name));
        }
    }
}
