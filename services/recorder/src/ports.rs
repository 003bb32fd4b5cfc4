//! The recorder's subscriptions, and draining them.

use std::fmt::Debug;

use anyhow::Result;
use iceoryx2::node::Node;
use iceoryx2::prelude::ZeroCopySend;
use runtime::ipc::{Inbox, Service, TopicKind, MAX_BUFFER};
use shared_types::{
    ActionCommand, ActionStatus, JointState, LinkDiagnostics, ObjectPoses, RobotState, Topics,
    TwistCommand,
};

use crate::channel::{Channel, Sample};

/// Every subscription of one instance.
pub(crate) struct Ports {
    states: Inbox<RobotState>,
    commands: Inbox<TwistCommand>,
    actions: Inbox<ActionCommand>,
    statuses: Inbox<ActionStatus>,
    objects: Inbox<ObjectPoses>,
    links: Inbox<LinkDiagnostics>,
    joints: Inbox<JointState>,
    /// Reused between drains so that draining allocates nothing.
    referring: Vec<Sample>,
}

/// A cyclic topic opened so that every sample is kept until read, not only the newest.
fn deep<T: Debug + ZeroCopySend + Copy + 'static>(
    node: &Node<Service>,
    topic: &str,
) -> Result<Inbox<T>> {
    Inbox::open_with_buffer(node, topic, TopicKind::Cyclic, MAX_BUFFER)
}

impl Ports {
    pub(crate) fn open(node: &Node<Service>, topics: &Topics) -> Result<Self> {
        Ok(Self {
            states: deep(node, &topics.robot_state())?,
            commands: deep(node, &topics.twist_command())?,
            objects: deep(node, &topics.object_poses())?,
            links: deep(node, &topics.link_diagnostics())?,
            joints: deep(node, &topics.joint_state())?,
            actions: Inbox::open(
                node,
                &topics.action_command(),
                Channel::ActionCommand.kind(),
            )?,
            statuses: Inbox::open(node, &topics.action_status(), Channel::ActionStatus.kind())?,
            referring: Vec::with_capacity(2 * MAX_BUFFER),
        })
    }

    /// Append everything unread to `batch`; returns how many robot states came.
    ///
    /// Commands and reports are read before the states: the state a message refers to was
    /// published before it, so the states read next include it. They are appended after the
    /// states, so that the writer knows the stamps of the states by the time it gets to the
    /// messages that refer to them.
    pub(crate) fn drain(&mut self, batch: &mut Vec<Sample>) -> Result<usize> {
        while let Some(m) = self.commands.next()? {
            self.referring.push(Sample::Command(m));
        }
        while let Some(m) = self.actions.next()? {
            self.referring.push(Sample::Action(m));
        }
        while let Some(m) = self.statuses.next()? {
            self.referring.push(Sample::Status(m));
        }
        let before = batch.len();
        while let Some(m) = self.states.next()? {
            batch.push(Sample::State(m));
        }
        let states = batch.len() - before;
        while let Some(m) = self.objects.next()? {
            batch.push(Sample::Objects(m));
        }
        while let Some(m) = self.links.next()? {
            batch.push(Sample::Link(m));
        }
        while let Some(m) = self.joints.next()? {
            batch.push(Sample::Joints(m));
        }
        batch.append(&mut self.referring);
        Ok(states)
    }
}
