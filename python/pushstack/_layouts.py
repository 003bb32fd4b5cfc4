"""The stack's messages as ctypes structures, its topics and their limits.

Generated from the messages' one description (shared-types) by the recorder's
`python_layouts` test: `PUSHSTACK_WRITE_PYTHON=1 cargo test -p recorder python_layouts`
writes it, and the same test fails while it differs. Do not edit.
"""

import ctypes
from collections import namedtuple

LAYOUT_VERSION = 6


class Pose(ctypes.Structure):
    _fields_ = [
        ("position", ctypes.c_double * 3),
        ("orientation", ctypes.c_double * 4),
    ]
    SIZE = 56
    COMPONENTS = {"position": ("x", "y", "z",), "orientation": ("x", "y", "z", "w",)}
    UNRECORDED = ()
    SEQ_OR_NONE = ()
    COUNTED = {}


class Twist(ctypes.Structure):
    _fields_ = [
        ("linear", ctypes.c_double * 3),
        ("angular", ctypes.c_double * 3),
    ]
    SIZE = 48
    COMPONENTS = {"linear": ("x", "y", "z",), "angular": ("x", "y", "z",)}
    UNRECORDED = ()
    SEQ_OR_NONE = ()
    COUNTED = {}


class Wrench(ctypes.Structure):
    _fields_ = [
        ("force", ctypes.c_double * 3),
        ("torque", ctypes.c_double * 3),
    ]
    SIZE = 48
    COMPONENTS = {"force": ("x", "y", "z",), "torque": ("x", "y", "z",)}
    UNRECORDED = ()
    SEQ_OR_NONE = ()
    COUNTED = {}


class ProtectiveStop(ctypes.Structure):
    _fields_ = [
        ("axis", ctypes.c_uint32),
        ("value", ctypes.c_double),
        ("limit", ctypes.c_double),
    ]
    SIZE = 24
    COMPONENTS = {}
    UNRECORDED = ()
    SEQ_OR_NONE = ()
    COUNTED = {}


class RobotState(ctypes.Structure):
    """What the plant measured in one cycle."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("tcp_pose", Pose),
        ("tcp_twist", Twist),
        ("wrench", Wrench),
        ("wrench_frame", ctypes.c_uint32),
        ("status", ctypes.c_uint32),
        ("applied_command_seq", ctypes.c_uint64),
        ("commands_missed", ctypes.c_uint64),
        ("commands_clamped", ctypes.c_uint64),
        ("commands_rejected", ctypes.c_uint64),
        ("workspace_clamped", ctypes.c_uint64),
        ("protective_stop", ProtectiveStop),
        ("sent_ns", ctypes.c_uint64),
    ]
    SIZE = 248
    COMPONENTS = {}
    UNRECORDED = ("sent_ns",)
    SEQ_OR_NONE = ("applied_command_seq",)
    COUNTED = {}
    TYPE_NAME = "pushstack.RobotState.v6"

    @classmethod
    def type_name(cls):
        """The iceoryx2 type name, as the stack's Rust processes give it."""
        return cls.TYPE_NAME


class TwistCommand(ctypes.Structure):
    """The controller's answer to one state."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("answers_state", ctypes.c_uint64),
        ("action_seq", ctypes.c_uint64),
        ("twist", Twist),
        ("frame", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("state_received_ns", ctypes.c_uint64),
        ("sent_ns", ctypes.c_uint64),
    ]
    SIZE = 96
    COMPONENTS = {}
    UNRECORDED = ("state_received_ns", "sent_ns",)
    SEQ_OR_NONE = ()
    COUNTED = {}
    TYPE_NAME = "pushstack.TwistCommand.v6"

    @classmethod
    def type_name(cls):
        """The iceoryx2 type name, as the stack's Rust processes give it."""
        return cls.TYPE_NAME


class ActionParams(ctypes.Structure):
    _fields_ = [
        ("speed", ctypes.c_double),
        ("end_force", ctypes.c_double),
        ("distance", ctypes.c_double),
        ("push_force", ctypes.c_double),
        ("push_damping", ctypes.c_double),
        ("support_force", ctypes.c_double),
        ("support_damping", ctypes.c_double),
        ("align_gain", ctypes.c_double),
        ("align_rate", ctypes.c_double),
        ("align_speed_limit", ctypes.c_double),
        ("lost_force", ctypes.c_double),
        ("lost_time", ctypes.c_double),
        ("regulation_lever", ctypes.c_double),
        ("align_deadband", ctypes.c_double),
        ("yaw_amplitude", ctypes.c_double),
        ("yaw_frequency", ctypes.c_double),
        ("yaw_gain", ctypes.c_double),
        ("calibration_time", ctypes.c_double),
        ("timeout", ctypes.c_double),
        ("wrench_filter_hz", ctypes.c_double),
    ]
    SIZE = 160
    COMPONENTS = {}
    UNRECORDED = ()
    SEQ_OR_NONE = ()
    COUNTED = {}


class ActionCommand(ctypes.Structure):
    """The order to start one action."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("kind", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("params", ActionParams),
    ]
    SIZE = 176
    COMPONENTS = {}
    UNRECORDED = ()
    SEQ_OR_NONE = ()
    COUNTED = {}
    TYPE_NAME = "pushstack.ActionCommand.v6"

    @classmethod
    def type_name(cls):
        """The iceoryx2 type name, as the stack's Rust processes give it."""
        return cls.TYPE_NAME


class ActionStatus(ctypes.Structure):
    """The start or end of an action."""

    _fields_ = [
        ("action_seq", ctypes.c_uint64),
        ("state_seq", ctypes.c_uint64),
        ("outcome", ctypes.c_uint32),
        ("reason", ctypes.c_uint32),
        ("max_force", ctypes.c_double),
        ("max_torque_z", ctypes.c_double),
        ("travelled", ctypes.c_double),
        ("align_switches", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("detail", ctypes.c_uint8 * 32),
    ]
    SIZE = 88
    COMPONENTS = {}
    UNRECORDED = ("reserved",)
    SEQ_OR_NONE = ()
    COUNTED = {}
    TYPE_NAME = "pushstack.ActionStatus.v6"

    @classmethod
    def type_name(cls):
        """The iceoryx2 type name, as the stack's Rust processes give it."""
        return cls.TYPE_NAME


class ObjectPoses(ctypes.Structure):
    """Ground-truth object poses."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("count", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
        ("poses", Pose * 16),
    ]
    SIZE = 920
    COMPONENTS = {}
    UNRECORDED = ("reserved",)
    SEQ_OR_NONE = ()
    COUNTED = {"poses": "count"}
    TYPE_NAME = "pushstack.ObjectPoses.v6"

    @classmethod
    def type_name(cls):
        """The iceoryx2 type name, as the stack's Rust processes give it."""
        return cls.TYPE_NAME


class LinkDiagnostics(ctypes.Structure):
    """Health of the robot link."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("state", ctypes.c_uint32),
        ("quality", ctypes.c_uint32),
        ("answer_rate", ctypes.c_double),
        ("latency", ctypes.c_double),
        ("jitter", ctypes.c_double),
        ("misses", ctypes.c_uint64),
        ("malformed", ctypes.c_uint64),
        ("foreign", ctypes.c_uint64),
        ("commands_missed", ctypes.c_uint64),
        ("commanded_tcp", Pose),
        ("last_fallback", ctypes.c_uint32),
        ("reserved", ctypes.c_uint32),
    ]
    SIZE = 144
    COMPONENTS = {}
    UNRECORDED = ("reserved",)
    SEQ_OR_NONE = ()
    COUNTED = {}
    TYPE_NAME = "pushstack.LinkDiagnostics.v6"

    @classmethod
    def type_name(cls):
        """The iceoryx2 type name, as the stack's Rust processes give it."""
        return cls.TYPE_NAME


class JointState(ctypes.Structure):
    """The arm's joints as the robot controller reports them."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("stamp_ns", ctypes.c_uint64),
        ("position", ctypes.c_double * 7),
        ("commanded_position", ctypes.c_double * 7),
        ("torque", ctypes.c_double * 7),
        ("external_torque", ctypes.c_double * 7),
    ]
    SIZE = 240
    COMPONENTS = {"position": ("a1", "a2", "a3", "a4", "a5", "a6", "a7",), "commanded_position": ("a1", "a2", "a3", "a4", "a5", "a6", "a7",), "torque": ("a1", "a2", "a3", "a4", "a5", "a6", "a7",), "external_torque": ("a1", "a2", "a3", "a4", "a5", "a6", "a7",)}
    UNRECORDED = ()
    SEQ_OR_NONE = ()
    COUNTED = {}
    TYPE_NAME = "pushstack.JointState.v6"

    @classmethod
    def type_name(cls):
        """The iceoryx2 type name, as the stack's Rust processes give it."""
        return cls.TYPE_NAME


Topic = namedtuple("Topic", "message kind history buffer")
"""One topic: its message, `cyclic` (only the newest sample matters) or `ordered`
(none may be lost), the samples a late subscriber still receives, and the buffer of an
ordinary subscriber."""

TOPICS = {
    "robot_state": Topic(RobotState, "cyclic", 1, 4),
    "twist_command": Topic(TwistCommand, "cyclic", 1, 4),
    "action_command": Topic(ActionCommand, "ordered", 16, 64),
    "action_status": Topic(ActionStatus, "ordered", 16, 64),
    "object_poses": Topic(ObjectPoses, "cyclic", 1, 4),
    "link_diagnostics": Topic(LinkDiagnostics, "cyclic", 1, 4),
    "joint_state": Topic(JointState, "cyclic", 1, 4),
}

# The iceoryx2 services: `pushstack/<instance>/<topic>` carries the messages and
# `pushstack/<instance>/<topic>/event` wakes the subscribers.
SERVICE_ROOT = "pushstack"
EVENT_SUFFIX = "/event"
# The topics' names in recordings and in the live view.
RECORDED_PREFIX = "/pushstack/"
# Limits each topic was created with: a subscriber may ask for at most MAX_BUFFER
# samples, and each topic admits MAX_SUBSCRIBERS subscribers (and as many listeners on
# its event service), the stack's own included.
MAX_BUFFER = 1024
MAX_PUBLISHERS = 1
MAX_SUBSCRIBERS = 8
MAX_LISTENERS = 8
MAX_NOTIFIERS = 4
MAX_NODES = 32
