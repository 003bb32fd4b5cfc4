//! Typed iceoryx2 topics for the stack.
//!
//! Subscribers cannot be attached to a wait set in iceoryx2, so every topic is paired with an
//! event service of the same name plus `/event`: the sender publishes, then notifies; the
//! receiver drains samples first and only sleeps on the event when nothing is there. That order
//! makes a notification sent before the receiver existed harmless.
//!
//! Every service of a topic is opened with the same settings, defined once here per
//! [`TopicKind`], so that whichever process comes first creates it compatibly for the others.

use std::fmt::Debug;
use std::sync::OnceLock;
use std::time::Duration;

use anyhow::{anyhow, Context, Result};
use iceoryx2::node::{Node, NodeBuilder, NodeState, NodeView};
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{
    ipc, CallbackProgression, Config, FileDescriptorBased, NodeName, ServiceName,
    SignalHandlingMode, ZeroCopySend,
};

/// The service type every process uses: inter-process, single-threaded ports.
pub type Service = ipc::Service;

/// The iceoryx2 configuration of the stack. Built in code so that no config file is searched
/// for (and no warning printed at every start); the defaults are what we want.
pub fn config() -> &'static Config {
    static CONFIG: OnceLock<Config> = OnceLock::new();
    CONFIG.get_or_init(Config::default)
}

/// Create this process's node. Signal handling stays with us ([`crate::signals`]), so iceoryx2
/// installs no handlers of its own.
pub fn node(role: &str, instance: &str) -> Result<Node<Service>> {
    let name = format!("{role}@{instance}");
    let name = NodeName::new(&name).map_err(|e| anyhow!("invalid node name `{name}`: {e:?}"))?;
    NodeBuilder::new()
        .name(&name)
        .config(config())
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Service>()
        .map_err(|e| anyhow!("cannot create iceoryx2 node `{name}`: {e:?}"))
}

/// How a topic is buffered.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TopicKind {
    /// A cyclic stream where only the newest sample matters (state, command, ground truth).
    /// Late joiners get the newest sample.
    Cyclic,
    /// A sequence of events none of which may be lost (actions, action reports). A receiver
    /// that joins late still gets what was sent before it (up to the history depth), so a
    /// sender never has to wait for its receivers to come up.
    Ordered,
}

/// The deepest buffer a subscriber may ask for (see [`Inbox::open_with_buffer`]): a recorder
/// that wakes every few milliseconds must not lose a single 1 kHz sample.
pub const MAX_BUFFER: usize = 1024;

impl TopicKind {
    /// The buffer of an ordinary subscriber.
    fn buffer(self) -> usize {
        match self {
            TopicKind::Cyclic => 4,
            TopicKind::Ordered => 64,
        }
    }
    fn history(self) -> usize {
        match self {
            TopicKind::Cyclic => 1,
            TopicKind::Ordered => 16,
        }
    }
}

// Headroom for restarted processes, the recorder and test probes.
const MAX_PUBLISHERS: usize = 4;
const MAX_SUBSCRIBERS: usize = 8;
const MAX_NODES: usize = 32;

fn service_name(name: &str) -> Result<ServiceName> {
    ServiceName::new(name).map_err(|e| anyhow!("invalid service name `{name}`: {e:?}"))
}

fn open_event(
    node: &Node<Service>,
    topic: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<Service>> {
    let name = shared_types::Topics::event_of(topic);
    node.service_builder(&service_name(&name)?)
        .event()
        .max_notifiers(MAX_PUBLISHERS)
        .max_listeners(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| anyhow!("cannot open event service `{name}`: {e:?}"))
}

fn open_pubsub<T: Debug + ZeroCopySend + 'static>(
    node: &Node<Service>,
    topic: &str,
    kind: TopicKind,
) -> Result<iceoryx2::service::port_factory::publish_subscribe::PortFactory<Service, T, ()>> {
    node.service_builder(&service_name(topic)?)
        .publish_subscribe::<T>()
        .history_size(kind.history())
        .subscriber_max_buffer_size(MAX_BUFFER)
        .enable_safe_overflow(true)
        .max_publishers(MAX_PUBLISHERS)
        .max_subscribers(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| {
            anyhow!(
                "cannot open topic `{topic}` for {}: {e:?} (a process built from another \
                 revision of the message types or of iceoryx2 is using it)",
                std::any::type_name::<T>()
            )
        })
}

/// The sending end of a topic.
pub struct Outbox<T: Debug + ZeroCopySend + 'static> {
    publisher: Publisher<Service, T, ()>,
    notifier: Notifier<Service>,
    topic: String,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Outbox<T> {
    /// Open `topic` for sending.
    pub fn open(node: &Node<Service>, topic: &str, kind: TopicKind) -> Result<Self> {
        let publisher = open_pubsub::<T>(node, topic, kind)?
            .publisher_builder()
            .create()
            .map_err(|e| anyhow!("cannot create publisher on `{topic}`: {e:?}"))?;
        let notifier = open_event(node, topic)?
            .notifier_builder()
            .create()
            .map_err(|e| anyhow!("cannot create notifier on `{topic}`: {e:?}"))?;
        Ok(Self {
            publisher,
            notifier,
            topic: topic.to_string(),
        })
    }

    /// Connect receivers that joined since the last send and hand them the history. A sender
    /// that may go quiet for a while (waiting in lockstep, waiting for an action) calls this
    /// while it waits, so that a late receiver is never left without the newest sample.
    pub fn refresh(&self) -> Result<()> {
        self.publisher
            .update_connections()
            .map_err(|e| anyhow!("cannot update connections on `{}`: {e}", self.topic))
    }

    /// Publish one message and wake the receivers.
    pub fn send(&self, message: T) -> Result<()> {
        let sample = self
            .publisher
            .loan_uninit()
            .map_err(|e| anyhow!("cannot loan a sample on `{}`: {e:?}", self.topic))?;
        sample
            .write_payload(message)
            .send()
            .map_err(|e| anyhow!("cannot send on `{}`: {e:?}", self.topic))?;
        self.notifier
            .notify()
            .map_err(|e| anyhow!("cannot notify on `{}`: {e:?}", self.topic))?;
        Ok(())
    }
}

/// The receiving end of a topic.
pub struct Inbox<T: Debug + ZeroCopySend + 'static> {
    subscriber: Subscriber<Service, T, ()>,
    listener: Listener<Service>,
    topic: String,
}

impl<T: Debug + ZeroCopySend + Copy + 'static> Inbox<T> {
    /// Open `topic` for receiving, with the ordinary buffer of its kind.
    pub fn open(node: &Node<Service>, topic: &str, kind: TopicKind) -> Result<Self> {
        Self::open_with_buffer(node, topic, kind, kind.buffer())
    }

    /// Open `topic` for receiving with a buffer of `buffer` samples (at most [`MAX_BUFFER`]);
    /// for receivers that must see every sample although they wake rarely.
    pub fn open_with_buffer(
        node: &Node<Service>,
        topic: &str,
        kind: TopicKind,
        buffer: usize,
    ) -> Result<Self> {
        let subscriber = open_pubsub::<T>(node, topic, kind)?
            .subscriber_builder()
            .buffer_size(buffer.clamp(1, MAX_BUFFER))
            .create()
            .map_err(|e| anyhow!("cannot create subscriber on `{topic}`: {e:?}"))?;
        let listener = open_event(node, topic)?
            .listener_builder()
            .create()
            .map_err(|e| anyhow!("cannot create listener on `{topic}`: {e:?}"))?;
        Ok(Self {
            subscriber,
            listener,
            topic: topic.to_string(),
        })
    }

    /// The oldest unread message, if any.
    pub fn next(&self) -> Result<Option<T>> {
        let sample = self
            .subscriber
            .receive()
            .map_err(|e| anyhow!("cannot receive on `{}`: {e:?}", self.topic))?;
        Ok(sample.map(|s| *s.payload()))
    }

    /// Drain everything unread and return the newest message, if any.
    pub fn latest(&self) -> Result<Option<T>> {
        let mut newest = None;
        while let Some(message) = self.next()? {
            newest = Some(message);
        }
        Ok(newest)
    }

    /// Sleep until a sender notifies or `timeout` passes. Returns whether a notification came.
    /// A signal cuts the wait short and counts as no notification: the caller checks
    /// [`crate::signals::stop_requested`], and a SIGSTOP/SIGCONT pair (a debugger, a job
    /// control stop) is no reason to fail.
    ///
    /// This is the listener's own timed wait: its timeout is a socket receive timeout, which
    /// the kernel counts in scheduler ticks (4 ms at 250 Hz). Good enough for the bounded
    /// waits of lockstep and of the supervisor; a wait to a deadline within the 1 kHz cycle
    /// uses [`Inbox::wait_until`].
    pub fn wait(&self, timeout: Duration) -> Result<bool> {
        let mut woken = false;
        match self.listener.timed_wait(|_| woken = true, timeout) {
            Ok(_) => Ok(woken),
            Err(ListenerWaitError::InterruptSignal) => Ok(false),
            Err(e) => Err(anyhow!("cannot wait on `{}`: {e:?}", self.topic)),
        }
    }

    /// Sleep until a sender notifies or `CLOCK_MONOTONIC` reaches `deadline_ns`; see
    /// [`Inbox::wait`].
    ///
    /// This waits on the listener's socket the way iceoryx2's WaitSet does (a poll on its
    /// descriptor), not through the listener's own timed wait, whose timeout the kernel counts
    /// in scheduler ticks and which costs two more system calls per wait. `ppoll` sleeps on a
    /// high-resolution timer, so a deadline within the 1 kHz cycle holds to the microsecond;
    /// and unlike the WaitSet it allocates nothing per wait.
    pub fn wait_until(&self, deadline_ns: u64) -> Result<bool> {
        // SAFETY: the descriptor is only used for this call, while the listener owns it.
        let fd = unsafe { self.listener.file_descriptor().native_handle() };
        if !crate::wait::poll_readable(fd, deadline_ns) {
            return Ok(false);
        }
        let mut woken = false;
        match self.listener.try_wait(|_| woken = true) {
            Ok(_) => Ok(woken),
            Err(ListenerWaitError::InterruptSignal) => Ok(false),
            Err(e) => Err(anyhow!("cannot wait on `{}`: {e:?}", self.topic)),
        }
    }

    /// Drop pending notifications without sleeping.
    pub fn clear_notifications(&self) -> Result<()> {
        self.listener
            .try_wait(|_| {})
            .map(|_| ())
            .map_err(|e| anyhow!("cannot clear notifications on `{}`: {e:?}", self.topic))
    }
}

impl<T: Debug + ZeroCopySend + Copy + 'static> crate::wait::Receive<T> for Inbox<T> {
    fn try_next(&mut self) -> Result<Option<T>> {
        self.next()
    }
    fn wait_readable(&mut self, deadline_ns: u64) -> Result<bool> {
        self.wait_until(deadline_ns)
    }
    fn drop_wake_ups(&mut self) -> Result<()> {
        self.clear_notifications()
    }
}

/// Liveness of one node, as iceoryx2's node registry sees it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Liveness {
    /// Registered and its process is alive.
    Alive,
    /// Registered but its process died (stale resources remain until cleaned).
    Dead,
    /// Not registered (never started, or exited cleanly).
    Absent,
}

/// Look up the node named `role@instance`. Costs a directory listing (0.2–1.4 ms): keep it
/// off the 1 kHz path.
pub fn liveness(role: &str, instance: &str) -> Result<Liveness> {
    let wanted = format!("{role}@{instance}");
    let mut found = Liveness::Absent;
    Node::<Service>::list(config(), |state| {
        let (name, status) = match &state {
            NodeState::Alive(view) => (
                view.details().as_ref().map(|d| d.name().to_string()),
                Liveness::Alive,
            ),
            NodeState::Dead(view) => (
                view.details().as_ref().map(|d| d.name().to_string()),
                Liveness::Dead,
            ),
            _ => (None, Liveness::Absent),
        };
        if name.as_deref() == Some(wanted.as_str()) {
            found = status;
            return CallbackProgression::Stop;
        }
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow!("cannot list iceoryx2 nodes: {e:?}"))?;
    Ok(found)
}

/// Remove what dead processes of any instance left in shared memory, so that a start after a
/// `kill -9` needs no manual cleanup. Returns how many dead nodes were cleaned.
pub fn clean_up_dead_nodes() -> Result<usize> {
    let mut dead = Vec::new();
    Node::<Service>::list(config(), |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    })
    .map_err(|e| anyhow!("cannot list iceoryx2 nodes: {e:?}"))?;
    let count = dead.len();
    for view in dead {
        view.try_remove_stale_resources()
            .map_err(|e| anyhow!("cannot remove stale resources of a dead node: {e:?}"))
            .context("cleaning up after a dead process")?;
    }
    Ok(count)
}
