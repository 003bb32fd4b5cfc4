//! The DDS side: one ROS 2 node with a publisher per outbound topic of the table and the stop
//! subscription. Publishing never waits: a reliable writer whose window is full drops the
//! sample (counted), so a slow or vanished subscriber cannot hold the bridge back.

use std::net::IpAddr;

use anyhow::{anyhow, Context as _, Result};
use ros2_client::qos::{Durability, History, WhenFull};
use ros2_client::{
    Context, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher, QosProfile,
    Subscription,
};
use ros2_msgs::standard::{Empty, JointState, PoseStamped, TfMessage, TwistStamped, WrenchStamped};
use ros2_msgs::topics::Qos;
use ros2_msgs::{RosTopic, Stamped};
use serde::Serialize;
use shared_types::{
    ActionCommand, ActionStatus, LinkDiagnostics, RequestKind, RobotState, TwistCommand,
};

use crate::relay::Outgoing;

/// The QoS of a row of the topic table.
fn profile(qos: Qos) -> QosProfile {
    let (_, transient_local, depth) = qos.parts();
    QosProfile::publisher_default()
        .reliability_reliable(WhenFull::Fail)
        .durability(if transient_local {
            Durability::TransientLocal
        } else {
            Durability::Volatile
        })
        .history(History::KeepLast {
            depth: depth as usize,
        })
}

/// `package/msg/Name` as ros2-client names a type.
fn message_type(full: &str) -> Result<MessageTypeName> {
    let mut parts = full.split('/');
    match (parts.next(), parts.next(), parts.next(), parts.next()) {
        (Some(package), Some("msg"), Some(name), None) => Ok(MessageTypeName::new(package, name)),
        _ => Err(anyhow!("`{full}` is not a message type name")),
    }
}

fn topic_of(
    node: &mut Node,
    namespace: &str,
    topic: RosTopic,
) -> Result<ros2_client::dds::rustdds::Topic> {
    let name = topic.name(namespace);
    let parsed = Name::parse(&name).map_err(|e| anyhow!("topic name {name}: {e:?}"))?;
    node.create_topic(
        &parsed,
        message_type(&topic.type_name())?,
        &profile(topic.qos()),
    )
    .with_context(|| format!("cannot create the topic {name}"))
}

fn publisher<M: Serialize>(
    node: &mut Node,
    namespace: &str,
    topic: RosTopic,
) -> Result<Publisher<M>> {
    let t = topic_of(node, namespace, topic)?;
    node.create_publisher(&t, None)
        .with_context(|| format!("cannot publish {}", topic.name(namespace)))
}

/// Where the next message on `topic` came from, if one came.
fn take(subscription: &Subscription<Empty>, topic: &str) -> Option<String> {
    match subscription.take() {
        Ok(Some((_, info))) => Some(format!("ros2 {topic} from {:?}", info.publisher_gid())),
        Ok(None) => None,
        Err(e) => {
            tracing::warn!("a malformed message on {topic}: {e:?}");
            None
        }
    }
}

/// The bridge's ROS 2 node.
pub(crate) struct Ros {
    wrench: Publisher<WrenchStamped>,
    tcp_pose: Publisher<PoseStamped>,
    tf: Publisher<TfMessage>,
    state: Publisher<Stamped<RobotState>>,
    twist: Publisher<TwistStamped>,
    command: Publisher<Stamped<TwistCommand>>,
    action: Publisher<Stamped<ActionCommand>>,
    status: Publisher<Stamped<ActionStatus>>,
    link: Publisher<Stamped<LinkDiagnostics>>,
    joints: Publisher<JointState>,
    stop: Subscription<Empty>,
    stop_topic: String,
    /// Only where the robot file allows a start from ROS 2.
    start: Option<(Subscription<Empty>, String)>,
    published: u64,
    failed: u64,
    // Declared last: the endpoints above go before their node.
    _node: Node,
}

impl Ros {
    /// Join DDS domain `domain` (on the interface with address `interface` only, if given)
    /// as the node `<namespace>/pushstack_bridge`.
    /// Listen for starts only if `accept_start`.
    pub(crate) fn open(
        namespace: &str,
        domain: u16,
        interface: Option<IpAddr>,
        accept_start: bool,
    ) -> Result<Self> {
        let context = match interface {
            Some(address) => {
                let participant = ros2_client::dds::rustdds::DomainParticipantBuilder::new(domain)
                    .with_only_networks([address])
                    .build()
                    .with_context(|| format!("cannot join DDS domain {domain} on {address}"))?;
                Context::from_domain_participant(participant)
            }
            None => Context::with_options(ros2_client::ContextOptions::new().domain_id(domain)),
        }
        .map_err(|e| anyhow!("cannot join DDS domain {domain}: {e:?}"))?;
        let node_name = NodeName::new(namespace, "pushstack_bridge")
            .map_err(|e| anyhow!("node name in {namespace}: {e:?}"))?;
        let mut node = context
            .new_node(node_name, NodeOptions::new().enable_rosout(false))
            .map_err(|e| anyhow!("cannot create the bridge's ROS 2 node: {e:?}"))?;
        let stop_topic = topic_of(&mut node, namespace, RosTopic::Stop)?;
        let stop = node
            .create_subscription(&stop_topic, None)
            .context("cannot subscribe to the stop topic")?;
        let start = if accept_start {
            let topic = topic_of(&mut node, namespace, RosTopic::Start)?;
            let subscription = node
                .create_subscription(&topic, None)
                .context("cannot subscribe to the start topic")?;
            Some((subscription, RosTopic::Start.name(namespace)))
        } else {
            None
        };
        Ok(Self {
            wrench: publisher(&mut node, namespace, RosTopic::Wrench)?,
            tcp_pose: publisher(&mut node, namespace, RosTopic::TcpPose)?,
            tf: publisher(&mut node, namespace, RosTopic::Tf)?,
            state: publisher(&mut node, namespace, RosTopic::RobotState)?,
            twist: publisher(&mut node, namespace, RosTopic::TwistCommand)?,
            command: publisher(&mut node, namespace, RosTopic::TwistCommandFull)?,
            action: publisher(&mut node, namespace, RosTopic::ActionCommand)?,
            status: publisher(&mut node, namespace, RosTopic::ActionStatus)?,
            link: publisher(&mut node, namespace, RosTopic::LinkDiagnostics)?,
            joints: publisher(&mut node, namespace, RosTopic::JointStates)?,
            stop,
            stop_topic: RosTopic::Stop.name(namespace),
            start,
            published: 0,
            failed: 0,
            _node: node,
        })
    }

    /// Send one message; a failure is counted and logged once in a while, never waited on.
    pub(crate) fn publish(&mut self, message: Outgoing) {
        let sent = match message {
            Outgoing::Wrench(m) => self.wrench.publish(m).is_ok(),
            Outgoing::TcpPose(m) => self.tcp_pose.publish(m).is_ok(),
            Outgoing::Tf(m) => self.tf.publish(m).is_ok(),
            Outgoing::State(m) => self.state.publish(m).is_ok(),
            Outgoing::Twist(m) => self.twist.publish(m).is_ok(),
            Outgoing::Command(m) => self.command.publish(m).is_ok(),
            Outgoing::Action(m) => self.action.publish(m).is_ok(),
            Outgoing::Status(m) => self.status.publish(m).is_ok(),
            Outgoing::Link(m) => self.link.publish(m).is_ok(),
            Outgoing::Joints(m) => self.joints.publish(m).is_ok(),
        };
        if sent {
            self.published += 1;
        } else {
            self.failed += 1;
            if self.failed.is_power_of_two() {
                tracing::warn!(
                    failed = self.failed,
                    "DDS refused samples (a reliable subscriber is behind); they are dropped"
                );
            }
        }
    }

    /// The next request heard and where it came from, stops first.
    pub(crate) fn next_request(&mut self) -> Option<(RequestKind, String)> {
        if let Some(source) = take(&self.stop, &self.stop_topic) {
            return Some((RequestKind::Hold, source));
        }
        let (subscription, topic) = self.start.as_ref()?;
        take(subscription, topic).map(|source| (RequestKind::Start, source))
    }

    /// Messages sent.
    pub(crate) fn published(&self) -> u64 {
        self.published
    }

    /// Messages DDS refused.
    pub(crate) fn failed(&self) -> u64 {
        self.failed
    }
}
