"""Subscribing to a running stack's topics through iceoryx2's Python package.

The stack keeps its iceoryx2 files per user: node and service files under
`$XDG_RUNTIME_DIR/pushstack/iceoryx2/` (or `$TMPDIR/pushstack-<uid>/iceoryx2/` when that is
not set) and shared memory under the prefix `iox2_u<uid>_`, so a program must use the same
configuration to see it; `Live` sets it up. Each topic admits `MAX_SUBSCRIBERS` subscribers in
all, the stack's own included: a program takes one per topic it subscribes to.
"""

import ctypes
import os
import tempfile
import time

import iceoryx2 as iox2

from . import _layouts as layouts


def iceoryx2_root():
    """The folder of the stack's iceoryx2 files, worked out as the stack's processes do."""
    runtime_dir = os.environ.get("XDG_RUNTIME_DIR")
    if runtime_dir and os.path.isabs(runtime_dir) and os.path.isdir(runtime_dir):
        root = os.path.join(runtime_dir, "pushstack")
    else:
        # Rust's `std::env::temp_dir`: $TMPDIR, else /tmp.
        root = os.path.join(os.environ.get("TMPDIR") or "/tmp", f"pushstack-{os.geteuid()}")
    return os.path.join(root, "iceoryx2") + "/"


def config():
    """The iceoryx2 configuration of the stack's processes."""
    cfg = iox2.config.default()
    cfg.global_cfg.root_path = iox2.Path.new(iceoryx2_root())
    cfg.global_cfg.prefix = iox2.FileName.new(f"iox2_u{os.geteuid()}_")
    return cfg


def service_name(instance, topic):
    """The iceoryx2 service of `topic` (a key of `TOPICS`) in `instance`."""
    return f"{layouts.SERVICE_ROOT}/{instance}/{topic}"


class Subscriber:
    """One topic of a running stack: its messages as ctypes structures, with a wake-up on
    every new one."""

    def __init__(self, node, instance, topic, buffer=None):
        if topic not in layouts.TOPICS:
            raise ValueError(
                f"no topic `{topic}`: the stack has {', '.join(layouts.TOPICS)}"
            )
        spec = layouts.TOPICS[topic]
        self.topic = topic
        self.message = spec.message
        name = service_name(instance, topic)
        # Opened, never created: a program does not make a topic the stack will not publish.
        service = (
            node.service_builder(iox2.ServiceName.new(name))
            .publish_subscribe(spec.message)
            .open()
        )
        depth = min(buffer or spec.buffer, layouts.MAX_BUFFER)
        self._subscriber = service.subscriber_builder().buffer_size(depth).create()
        event = (
            node.service_builder(iox2.ServiceName.new(name + layouts.EVENT_SUFFIX))
            .event()
            .open()
        )
        self._listener = event.listener_builder().create()

    def receive(self):
        """The oldest unread message (a copy), or None."""
        sample = self._subscriber.receive()
        if sample is None:
            return None
        message = self.message()
        ctypes.memmove(ctypes.byref(message), sample.payload_ptr, ctypes.sizeof(message))
        sample.delete()
        return message

    def wait(self, timeout):
        """The next message, waiting up to `timeout` seconds for it; None if none came."""
        deadline = time.monotonic() + timeout
        while True:
            message = self.receive()
            if message is not None:
                return message
            left = deadline - time.monotonic()
            if left <= 0:
                return None
            # Wake-ups are only hints: whatever woke us, the inbox is read again.
            self._listener.timed_wait(iox2.Duration.from_secs_f64(min(left, 0.1)))

    def close(self):
        """Give the subscriber's place on the topic back."""
        self._listener.delete()
        self._subscriber.delete()


class Live:
    """A running stack of `instance`, as `supervisor run --instance NAME` names it."""

    def __init__(self, instance, name="python"):
        self.instance = instance
        self._node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(f"{name}@{instance}"))
            .config(config())
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        self._subscribers = []

    def subscribe(self, topic, buffer=None, timeout=0.0):
        """A `Subscriber` of `topic`. The topic exists once the stack has started; with a
        `timeout` (s), wait that long for it."""
        deadline = time.monotonic() + timeout
        while True:
            try:
                subscriber = Subscriber(self._node, self.instance, topic, buffer)
                break
            except Exception as error:  # iceoryx2 raises its own kinds for a missing service
                if time.monotonic() >= deadline:
                    raise RuntimeError(
                        f"cannot subscribe to {service_name(self.instance, topic)}: {error}"
                        " (is a stack of this instance running, as this user?)"
                    ) from error
                time.sleep(0.05)
        self._subscribers.append(subscriber)
        return subscriber

    def close(self):
        for subscriber in self._subscribers:
            subscriber.close()
        self._subscribers.clear()
        self._node = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
