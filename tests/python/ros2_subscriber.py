"""A ROS 2 computer on the lab network, played by Eclipse Cyclone DDS (the default middleware
of several ROS 2 releases), with no line of the stack's code: it subscribes to the bridge's
topics under ROS 2's DDS naming, decodes them with the standard ROS 2 definitions (written
out below as ROS 2 ships them) and the stack's shipped `pushstack_msgs` .msg files, and prints
what it received as JSON. With --stop-after N it publishes std_msgs/msg/Empty on the stop
topic once N wrench messages have come, as `ros2 topic pub --once` would.
"""

import argparse
import json
import pathlib
import sys
import time
import types as pytypes
from dataclasses import dataclass

import cyclonedds.idl.types as t
from cyclonedds.core import Policy, Qos
from cyclonedds.domain import DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

# The standard definitions, as in ROS 2's common_interfaces and rcl_interfaces.
STANDARD = {
    "builtin_interfaces/Time": "int32 sec\nuint32 nanosec",
    "std_msgs/Header": "builtin_interfaces/Time stamp\nstring frame_id",
    "std_msgs/Empty": "uint8 structure_needs_at_least_one_member",
    "geometry_msgs/Vector3": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Point": "float64 x\nfloat64 y\nfloat64 z",
    "geometry_msgs/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1",
    "geometry_msgs/Pose": "Point position\nQuaternion orientation",
    "geometry_msgs/PoseStamped": "std_msgs/Header header\nPose pose",
    "geometry_msgs/Wrench": "Vector3 force\nVector3 torque",
    "geometry_msgs/WrenchStamped": "std_msgs/Header header\nWrench wrench",
    "geometry_msgs/Twist": "Vector3 linear\nVector3 angular",
    "geometry_msgs/TwistStamped": "std_msgs/Header header\nTwist twist",
    "geometry_msgs/Transform": "Vector3 translation\nQuaternion rotation",
    "geometry_msgs/TransformStamped": (
        "std_msgs/Header header\nstring child_frame_id\nTransform transform"
    ),
    "tf2_msgs/TFMessage": "geometry_msgs/TransformStamped[] transforms",
}

PRIMITIVES = {
    "bool": t.uint8,
    "uint8": t.uint8,
    "int32": t.int32,
    "uint32": t.uint32,
    "int64": t.int64,
    "uint64": t.uint64,
    "float64": t.float64,
    "string": str,
}


class Types:
    """IDL classes built from .msg definitions, ROS 2's IDL mapping of each."""

    def __init__(self, own_dir):
        self.texts = dict(STANDARD)
        for path in sorted(pathlib.Path(own_dir).glob("*.msg")):
            self.texts[f"pushstack_msgs/{path.stem}"] = path.read_text()
        self.built = {}

    def get(self, name):
        if name not in self.built:
            self.built[name] = self._build(name)
        return self.built[name]

    def _field_type(self, package, spec):
        base, _, array = spec.partition("[")
        if base in PRIMITIVES:
            inner = PRIMITIVES[base]
        else:
            inner = self.get(base if "/" in base else f"{package}/{base}")
        if not array:
            return inner
        bound = array.rstrip("]")
        if bound == "":
            return t.sequence[inner]
        if bound.startswith("<="):
            return t.sequence[inner, int(bound[2:])]
        return t.array[inner, int(bound)]

    def _build(self, name):
        package, leaf = name.split("/")
        fields = {}
        for line in self.texts[name].splitlines():
            line = line.split("#")[0].strip()
            if not line:
                continue
            if "=" in line:
                continue  # a constant
            parts = line.split()
            fields[parts[1]] = self._field_type(package, parts[0])
        namespace = {"__annotations__": fields}
        cls = pytypes.new_class(
            leaf,
            (IdlStruct,),
            {"typename": f"{package}::msg::dds_::{leaf}_"},
            lambda body: body.update(namespace),
        )
        return dataclass(cls)


def stamp(header):
    return [header.stamp.sec, header.stamp.nanosec]


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--domain", type=int, default=0)
    parser.add_argument("--namespace", default="/pushstack")
    parser.add_argument("--msg-dir", required=True)
    parser.add_argument("--timeout", type=float, default=120.0)
    parser.add_argument("--silent-after", type=float, default=3.0)
    parser.add_argument("--stop-after", type=int, default=0)
    parser.add_argument("--start-after", type=int, default=0)
    args = parser.parse_args()

    types = Types(args.msg_dir)
    participant = DomainParticipant(args.domain)
    qos = Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.Durability.Volatile,
        Policy.History.KeepLast(100000),
    )
    ns = args.namespace.rstrip("/")

    # A late joiner still gets the action reports: their writer keeps them (transient local).
    late_qos = Qos(
        Policy.Reliability.Reliable(duration(seconds=1)),
        Policy.Durability.TransientLocal,
        Policy.History.KeepLast(100),
    )

    def reader(topic, type_name, qos=qos):
        dds_name = "rt" + (topic if topic.startswith("/") else f"{ns}/{topic}")
        return DataReader(participant, Topic(participant, dds_name, types.get(type_name)), qos=qos)

    readers = {
        "wrench": reader("wrench", "geometry_msgs/WrenchStamped"),
        "tcp_pose": reader("tcp_pose", "geometry_msgs/PoseStamped"),
        "robot_state": reader("robot_state", "pushstack_msgs/RobotState"),
        "tf": reader("/tf", "tf2_msgs/TFMessage"),
        "twist_command": reader("twist_command", "geometry_msgs/TwistStamped"),
        "action_status": reader("action_status", "pushstack_msgs/ActionStatus", late_qos),
    }
    start_writer = None
    if args.start_after:
        start_topic = Topic(participant, f"rt{ns}/start", types.get("std_msgs/Empty"))
        start_writer = DataWriter(participant, start_topic, qos=qos)
    stop_writer = None
    if args.stop_after:
        stop_type = types.get("std_msgs/Empty")
        stop_topic = Topic(participant, f"rt{ns}/stop", stop_type)
        stop_writer = DataWriter(participant, stop_topic, qos=qos)

    out = {name: [] for name in readers}
    out["stop_sent"] = None
    out["start_sent"] = None
    started = time.monotonic()
    last = None
    while time.monotonic() - started < args.timeout:
        got = 0
        for name, r in readers.items():
            for sample in r.take(N=1000):
                # A writer that goes away leaves an invalid sample (its unregistration).
                if type(sample).__name__ == "InvalidSample":
                    continue
                got += 1
                if name == "wrench":
                    w = sample.wrench
                    out[name].append(
                        stamp(sample.header)
                        + [sample.header.frame_id, w.force.x, w.force.y, w.force.z,
                           w.torque.x, w.torque.y, w.torque.z]
                    )
                elif name == "tcp_pose":
                    p = sample.pose
                    out[name].append(
                        stamp(sample.header)
                        + [sample.header.frame_id, p.position.x, p.position.y, p.position.z,
                           p.orientation.x, p.orientation.y, p.orientation.z, p.orientation.w]
                    )
                elif name == "robot_state":
                    f = sample.wrench
                    out[name].append(
                        stamp(sample.header)
                        + [sample.seq, sample.stamp_ns, f.force.x, f.force.y, f.force.z,
                           f.torque.x, f.torque.y, f.torque.z, sample.status]
                    )
                elif name == "tf":
                    out[name].append([
                        [tr.header.frame_id, tr.child_frame_id, tr.transform.translation.x,
                         tr.transform.translation.y, tr.transform.translation.z]
                        for tr in sample.transforms
                    ])
                elif name == "twist_command":
                    tw = sample.twist
                    out[name].append(
                        stamp(sample.header)
                        + [sample.header.frame_id, tw.linear.x, tw.linear.y, tw.linear.z,
                           tw.angular.x, tw.angular.y, tw.angular.z]
                    )
                elif name == "action_status":
                    out[name].append(
                        [sample.action_seq, sample.state_seq, sample.outcome, sample.reason,
                         sample.detail]
                    )
        if got:
            last = time.monotonic()
        if start_writer is not None and out["start_sent"] is None:
            if len(out["robot_state"]) >= args.start_after:
                start_writer.write(types.get("std_msgs/Empty")(structure_needs_at_least_one_member=0))
                out["start_sent"] = out["robot_state"][-1][2]
        if stop_writer is not None and out["stop_sent"] is None:
            if len(out["wrench"]) >= args.stop_after:
                stop_writer.write(types.get("std_msgs/Empty")(structure_needs_at_least_one_member=0))
                out["stop_sent"] = len(out["wrench"])
        if last is not None and time.monotonic() - last > args.silent_after:
            break
        time.sleep(0.005)
    json.dump(out, sys.stdout)


if __name__ == "__main__":
    main()
