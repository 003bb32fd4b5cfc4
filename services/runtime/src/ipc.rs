//! Typed iceoryx2 topics for the stack.
//!
//! Subscribers cannot be attached to a wait set in iceoryx2, so every topic is paired with an
//! event service of the same name plus `/event`: the sender publishes, then notifies; the
//! receiver drains samples first and only sleeps on the event when nothing is there. That order
//! makes a notification sent before the receiver existed harmless.
//!
//! Every service of a topic is opened with the same settings, defined once here per
//! [`TopicKind`], so that whichever process comes first creates it compatibly for the others.
//!
//! Every error keeps iceoryx2's own as its cause (printed with `{:#}`, and found with
//! `downcast_ref`), under a message that names the topic and what failed on it; opening a
//! service also says what the error kind means for the stack, when it tells.

use std::fmt::Debug;
use std::sync::OnceLock;
use std::time::Duration;

use anyhow::{Context, Result};
use iceoryx2::node::{Node, NodeBuilder, NodeState, NodeView};
use iceoryx2::port::listener::{Listener, ListenerCreateError, ListenerWaitError};
use iceoryx2::port::notifier::{Notifier, NotifierCreateError};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::port::update_connections::UpdateConnections;
use iceoryx2::prelude::{
    ipc, CallbackProgression, Config, FileDescriptorBased, NodeName, ServiceName,
    SignalHandlingMode, ZeroCopySend,
};
use iceoryx2::service::builder::event::{EventCreateError, EventOpenError, EventOpenOrCreateError};
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeCreateError, PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};

/// The service type every process uses: inter-process, single-threaded ports.
pub type Service = ipc::Service;

/// The iceoryx2 configuration of the stack. Built in code so that no config file is searched
/// for (and no warning printed at every start). iceoryx2's defaults put every user's node and
/// service files in one `/tmp/iceoryx2`, which its first user makes closed to the others, and
/// every shared-memory segment under one prefix: here each user gets a folder of their own
/// ([`crate::paths::iceoryx2_dir`]) and a prefix with their uid, so that two users' stacks
/// never meet, and neither can keep the other from starting.
pub fn config() -> Result<&'static Config> {
    static CONFIG: OnceLock<Result<Config, String>> = OnceLock::new();
    CONFIG
        .get_or_init(|| per_user_config().map_err(|e| format!("{e:#}")))
        .as_ref()
        .map_err(|e| anyhow::anyhow!("cannot set up iceoryx2's files: {e}"))
}

fn per_user_config() -> Result<Config> {
    use iceoryx2::prelude::SemanticString;
    let mut config = Config::default();
    let dir = crate::paths::iceoryx2_dir()?;
    // iceoryx2 joins file names onto the root path as they are: it must end with a separator.
    let root = format!("{}/", dir.display());
    let root = iceoryx2::prelude::Path::new(root.as_bytes())
        .map_err(|e| anyhow::anyhow!("{} is no path iceoryx2 takes: {e:?}", dir.display()))?;
    config.global.set_root_path(&root);
    let prefix = format!("iox2_u{}_", crate::paths::effective_uid());
    config.global.prefix = iceoryx2::prelude::FileName::new(prefix.as_bytes())
        .map_err(|e| anyhow::anyhow!("`{prefix}` is no file name iceoryx2 takes: {e:?}"))?;
    Ok(config)
}

/// Create this process's node. Signal handling stays with us ([`crate::signals`]), so iceoryx2
/// installs no handlers of its own.
pub fn node(role: &str, instance: &str) -> Result<Node<Service>> {
    let name = format!("{role}@{instance}");
    let name = NodeName::new(&name).with_context(|| format!("invalid node name `{name}`"))?;
    NodeBuilder::new()
        .name(&name)
        .config(config()?)
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<Service>()
        .with_context(|| format!("cannot create iceoryx2 node `{name}`"))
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
    pub fn buffer(self) -> usize {
        match self {
            TopicKind::Cyclic => 4,
            TopicKind::Ordered => 64,
        }
    }
    /// How many of the newest samples a subscriber that joins late receives.
    pub fn history(self) -> usize {
        match self {
            TopicKind::Cyclic => 1,
            TopicKind::Ordered => 16,
        }
    }
}

// Every topic has one sender by design (the plant publishes states, the controller commands
// and reports, the supervisor actions), and admitting exactly one makes that structural: a
// second controller or plant started against a running instance cannot publish at all, so two
// stacks can never drive one robot. Notifiers only wake receivers and keep some headroom.
/// Publishers per topic.
pub const MAX_PUBLISHERS: usize = 1;
/// Notifiers per topic's event service.
pub const MAX_NOTIFIERS: usize = 4;
/// Subscribers per topic, and listeners per topic's event service: the stack's own and a few
/// more (a recorder, a Python program).
pub const MAX_SUBSCRIBERS: usize = 8;
/// Nodes per topic.
pub const MAX_NODES: usize = 32;

fn service_name(name: &str) -> Result<ServiceName> {
    ServiceName::new(name).with_context(|| format!("invalid service name `{name}`"))
}

/// What an open failure means for the stack, for the kinds that tell.
mod hint {
    pub const TYPES: &str =
        "it carries another message type: a process built from another revision of the \
         message types is using it";
    pub const VERSION: &str =
        "it was made by another version of iceoryx2: a process built from another revision \
         of this stack is using it";
    pub const SETTINGS: &str =
        "it was made with other settings: a process built from another revision of this \
         stack is using it";
    pub const PATTERN: &str = "the name belongs to a service of another kind";
    pub const CROWDED: &str =
        "as many processes have it open as it admits: are processes of an earlier run of \
         this instance still alive?";
    pub const PERMISSIONS: &str = "it belongs to another user";
    pub const DAMAGED: &str =
        "its shared memory is damaged or half made, as a process that crashed leaves it";
    pub const CLOSING: &str = "it is being removed: try again in a moment";
}

/// `e`, kept as the cause, under what failed and (when the error kind tells) why.
fn failure<E>(e: E, what: String, why: Option<&str>) -> anyhow::Error
where
    E: std::error::Error + Send + Sync + 'static,
{
    let message = match why {
        Some(why) => format!("{what} ({why})"),
        None => what,
    };
    anyhow::Error::new(e).context(message)
}

fn pubsub_open_hint(e: &PublishSubscribeOpenOrCreateError) -> Option<&'static str> {
    use PublishSubscribeOpenError as Open;
    match e {
        PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(open) => match open {
            Open::IncompatibleTypes => Some(hint::TYPES),
            Open::VersionMismatch => Some(hint::VERSION),
            Open::IncompatibleMessagingPattern => Some(hint::PATTERN),
            Open::IncompatibleAttributes
            | Open::DoesNotSupportRequestedMinBufferSize
            | Open::DoesNotSupportRequestedMinHistorySize
            | Open::DoesNotSupportRequestedMinSubscriberBorrowedSamples
            | Open::DoesNotSupportRequestedAmountOfPublishers
            | Open::DoesNotSupportRequestedAmountOfSubscribers
            | Open::DoesNotSupportRequestedAmountOfNodes
            | Open::IncompatibleOverflowBehavior => Some(hint::SETTINGS),
            Open::ExceedsMaxNumberOfNodes => Some(hint::CROWDED),
            Open::InsufficientPermissions => Some(hint::PERMISSIONS),
            Open::ServiceInCorruptedState | Open::HangsInCreation => Some(hint::DAMAGED),
            Open::IsMarkedForDestruction => Some(hint::CLOSING),
            _ => None,
        },
        PublishSubscribeOpenOrCreateError::PublishSubscribeCreateError(create) => match create {
            PublishSubscribeCreateError::InsufficientPermissions => Some(hint::PERMISSIONS),
            PublishSubscribeCreateError::ServiceInCorruptedState
            | PublishSubscribeCreateError::HangsInCreation => Some(hint::DAMAGED),
            _ => None,
        },
        _ => None,
    }
}

fn event_open_hint(e: &EventOpenOrCreateError) -> Option<&'static str> {
    use EventOpenError as Open;
    match e {
        EventOpenOrCreateError::EventOpenError(open) => match open {
            Open::VersionMismatch => Some(hint::VERSION),
            Open::IncompatibleMessagingPattern => Some(hint::PATTERN),
            Open::IncompatibleAttributes
            | Open::IncompatibleDeadline
            | Open::IncompatibleNotifierCreatedEvent
            | Open::IncompatibleNotifierDroppedEvent
            | Open::IncompatibleNotifierDeadEvent
            | Open::DoesNotSupportRequestedAmountOfNotifiers
            | Open::DoesNotSupportRequestedAmountOfListeners
            | Open::DoesNotSupportRequestedMaxEventId
            | Open::DoesNotSupportRequestedAmountOfNodes => Some(hint::SETTINGS),
            Open::ExceedsMaxNumberOfNodes => Some(hint::CROWDED),
            Open::InsufficientPermissions => Some(hint::PERMISSIONS),
            Open::ServiceInCorruptedState | Open::HangsInCreation => Some(hint::DAMAGED),
            Open::IsMarkedForDestruction => Some(hint::CLOSING),
            _ => None,
        },
        EventOpenOrCreateError::EventCreateError(create) => match create {
            EventCreateError::InsufficientPermissions => Some(hint::PERMISSIONS),
            EventCreateError::ServiceInCorruptedState => Some(hint::DAMAGED),
            _ => None,
        },
        _ => None,
    }
}

/// Why a port could not be made, for the kinds that tell.
fn port_hint(full: bool, limit: usize, ports: &'static str) -> Option<String> {
    full.then(|| {
        format!(
            "it has the {limit} {ports} it admits: are processes of an earlier run of this \
             instance still alive?"
        )
    })
}

fn open_event(
    node: &Node<Service>,
    topic: &str,
) -> Result<iceoryx2::service::port_factory::event::PortFactory<Service>> {
    let name = shared_types::Topics::event_of(topic);
    node.service_builder(&service_name(&name)?)
        .event()
        .max_notifiers(MAX_NOTIFIERS)
        .max_listeners(MAX_SUBSCRIBERS)
        .max_nodes(MAX_NODES)
        .open_or_create()
        .map_err(|e| {
            let why = event_open_hint(&e);
            failure(
                e,
                format!("cannot open the event service `{name}` of topic `{topic}`"),
                why,
            )
        })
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
            let why = pubsub_open_hint(&e);
            failure(
                e,
                format!(
                    "cannot open topic `{topic}` for {}",
                    std::any::type_name::<T>()
                ),
                why,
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
            .map_err(|e| {
                let why = matches!(e, PublisherCreateError::ExceedsMaxSupportedPublishers).then(|| {
                    "another process publishes on it already, and a topic admits one publisher: \
                     a stack of this instance is running, or a process of an earlier run of it \
                     is still alive"
                        .to_string()
                });
                failure(
                    e,
                    format!("cannot create a publisher on topic `{topic}`"),
                    why.as_deref(),
                )
            })?;
        let notifier = open_event(node, topic)?
            .notifier_builder()
            .create()
            .map_err(|e| {
                let why = port_hint(
                    matches!(e, NotifierCreateError::ExceedsMaxSupportedNotifiers),
                    MAX_NOTIFIERS,
                    "notifiers",
                );
                failure(
                    e,
                    format!("cannot create a notifier on topic `{topic}`"),
                    why.as_deref(),
                )
            })?;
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
            .with_context(|| format!("cannot update the connections on topic `{}`", self.topic))
    }

    /// Publish one message and wake the receivers.
    pub fn send(&self, message: T) -> Result<()> {
        let sample = self
            .publisher
            .loan_uninit()
            .with_context(|| format!("cannot loan a sample on topic `{}`", self.topic))?;
        sample
            .write_payload(message)
            .send()
            .with_context(|| format!("cannot send on topic `{}`", self.topic))?;
        self.notifier
            .notify()
            .with_context(|| format!("cannot notify the receivers of topic `{}`", self.topic))?;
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
            .map_err(|e| {
                let why = port_hint(
                    matches!(e, SubscriberCreateError::ExceedsMaxSupportedSubscribers),
                    MAX_SUBSCRIBERS,
                    "subscribers",
                );
                failure(
                    e,
                    format!("cannot create a subscriber on topic `{topic}`"),
                    why.as_deref(),
                )
            })?;
        let listener = open_event(node, topic)?
            .listener_builder()
            .create()
            .map_err(|e| {
                let why = port_hint(
                    matches!(e, ListenerCreateError::ExceedsMaxSupportedListeners),
                    MAX_SUBSCRIBERS,
                    "listeners",
                );
                failure(
                    e,
                    format!("cannot create a listener on topic `{topic}`"),
                    why.as_deref(),
                )
            })?;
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
            .with_context(|| format!("cannot receive on topic `{}`", self.topic))?;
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
            Err(e) => Err(failure(
                e,
                format!("cannot wait on topic `{}`", self.topic),
                None,
            )),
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
            Err(e) => Err(failure(
                e,
                format!("cannot wait on topic `{}`", self.topic),
                None,
            )),
        }
    }

    /// Drop pending notifications without sleeping.
    pub fn clear_notifications(&self) -> Result<()> {
        self.listener
            .try_wait(|_| {})
            .map(|_| ())
            .with_context(|| format!("cannot clear the notifications of topic `{}`", self.topic))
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
    Node::<Service>::list(config()?, |state| {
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
    .context("cannot list iceoryx2 nodes")?;
    Ok(found)
}

/// Remove what dead processes of any instance left in shared memory, so that a start after a
/// `kill -9` needs no manual cleanup. Returns how many dead nodes were cleaned.
pub fn clean_up_dead_nodes() -> Result<usize> {
    let mut dead = Vec::new();
    Node::<Service>::list(config()?, |state| {
        if let NodeState::Dead(view) = state {
            dead.push(view);
        }
        CallbackProgression::Continue
    })
    .context("cannot list iceoryx2 nodes")?;
    let count = dead.len();
    for view in dead {
        view.try_remove_stale_resources()
            .context("cannot remove stale resources of a dead node")
            .context("cleaning up after a dead process")?;
    }
    Ok(count)
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::TwistCommand;

    /// Same size as nothing the stack sends, and another type name: what a process built from
    /// another revision of the message types opens a topic with.
    #[repr(C)]
    #[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
    #[type_name("pushstack.TwistCommand.v0")]
    struct OldCommand {
        seq: u64,
    }

    fn instance(tag: &str) -> String {
        format!("ipc-errors-{tag}-{}", std::process::id())
    }

    #[test]
    fn a_topic_of_another_type_names_the_topic_and_the_incompatible_type() {
        let inst = instance("types");
        let node = node("a", &inst).unwrap();
        let topic = format!("pushstack/{inst}/twist_command");
        let _old = Outbox::<OldCommand>::open(&node, &topic, TopicKind::Cyclic).unwrap();
        let Err(e) = Inbox::<TwistCommand>::open(&node, &topic, TopicKind::Cyclic) else {
            panic!("a topic of another type opened");
        };
        let text = format!("{e:#}");
        assert!(
            text.starts_with(&format!("cannot open topic `{topic}` for ")),
            "{text}"
        );
        assert!(text.contains("TwistCommand"), "{text}");
        assert!(
            text.contains("another revision of the message types"),
            "{text}"
        );
        assert!(text.contains("IncompatibleTypes"), "{text}");
        assert!(!text.contains("version of iceoryx2"), "{text}");
        // The kind survives typed, for a caller that wants to tell it apart.
        assert!(matches!(
            e.downcast_ref::<PublishSubscribeOpenOrCreateError>(),
            Some(
                PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                    PublishSubscribeOpenError::IncompatibleTypes
                )
            )
        ));
    }

    #[test]
    fn a_topic_admits_one_publisher_and_a_second_is_told_why() {
        let inst = instance("full");
        let first = node("a", &inst).unwrap();
        let second = node("b", &inst).unwrap();
        let topic = format!("pushstack/{inst}/twist_command");
        let _sender = Outbox::<TwistCommand>::open(&first, &topic, TopicKind::Cyclic).unwrap();
        // From another node, as a second controller would be.
        let Err(e) = Outbox::<TwistCommand>::open(&second, &topic, TopicKind::Cyclic) else {
            panic!("a second publisher joined the topic");
        };
        let text = format!("{e:#}");
        assert!(
            text.starts_with(&format!("cannot create a publisher on topic `{topic}`")),
            "{text}"
        );
        assert!(text.contains("a topic admits one publisher"), "{text}");
        assert!(text.contains("ExceedsMaxSupportedPublishers"), "{text}");
        assert!(!text.contains("revision"), "{text}");
        assert!(e.downcast_ref::<PublisherCreateError>().is_some());
    }

    #[test]
    fn a_bad_name_is_named_with_its_kind() {
        let long = "x".repeat(NodeName::max_len() + 1);
        let e = node("a", &long).unwrap_err();
        let text = format!("{e:#}");
        assert!(
            text.starts_with(&format!("invalid node name `a@{long}`")),
            "{text}"
        );
        assert!(text.contains("ExceedsMaximumLength"), "{text}");
    }

    #[test]
    fn every_open_failure_kind_that_blames_a_revision_says_which() {
        use PublishSubscribeOpenError as Open;
        let open = PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError;
        assert_eq!(
            pubsub_open_hint(&open(Open::VersionMismatch)),
            Some(hint::VERSION)
        );
        assert_eq!(
            pubsub_open_hint(&open(Open::IncompatibleTypes)),
            Some(hint::TYPES)
        );
        assert_eq!(
            pubsub_open_hint(&open(Open::DoesNotSupportRequestedMinBufferSize)),
            Some(hint::SETTINGS)
        );
        // Kinds that say nothing about revisions blame none.
        for kind in [Open::DoesNotExist, Open::InternalFailure, Open::Interrupt] {
            assert_eq!(pubsub_open_hint(&open(kind)), None, "{kind:?}");
        }
        assert_eq!(
            pubsub_open_hint(&PublishSubscribeOpenOrCreateError::SystemInFlux),
            None
        );
        assert_eq!(
            event_open_hint(&EventOpenOrCreateError::EventOpenError(
                EventOpenError::VersionMismatch
            )),
            Some(hint::VERSION)
        );
        assert_eq!(
            event_open_hint(&EventOpenOrCreateError::EventCreateError(
                EventCreateError::AlreadyExists
            )),
            None
        );
    }
}
