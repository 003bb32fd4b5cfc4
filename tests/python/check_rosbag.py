"""Reads a rosbag2 bag written by `supervisor export --ros2` with independent readers and
prints what it found as JSON, for tests/tests/rosbag.rs to judge.

Usage: check_rosbag.py BAG_DIR RECORDING.mcap MSG_DIR

- rosbags: the bag's metadata, every message of every topic decoded with a typestore of ROS 2
  Jazzy's standard types and the `pushstack_msgs` types registered from the repository's
  `.msg` files (MSG_DIR); each schema in the bag parsed with rosbags' msg parser too, and
  compared with the type the typestore holds.
- mcap: the storage file's profile, schema and message encodings, channel metadata.
- the original recording (JSON messages, read with mcap): every wrench, TCP pose and state in
  the bag against the recorded state of the same seq.
"""

import json
import sys
from pathlib import Path

from mcap.reader import make_reader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from ruamel.yaml import YAML


def stamp_ns(header):
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


def xyz(v):
    return [v.x, v.y, v.z]


def recorded_states(path):
    """The recorded JSON states, in the order recorded."""
    states = []
    with open(path, "rb") as f:
        for _, channel, message in make_reader(f).iter_messages(log_time_order=False):
            if channel.topic.endswith("/robot_state") and channel.message_encoding == "json":
                states.append(json.loads(message.data))
    return states


def vec(d):
    return [d[k] for k in "xyz"]


def main():
    bag_dir, recording, msg_dir = (Path(a) for a in sys.argv[1:4])
    out = {}

    typestore = get_typestore(Stores.ROS2_JAZZY)
    own = {}
    for msg in sorted(msg_dir.glob("*.msg")):
        own.update(get_types_from_msg(msg.read_text(), f"pushstack_msgs/msg/{msg.stem}"))
    typestore.register(own)
    out["registered"] = sorted(own)

    states = recorded_states(recording)
    out["recorded_states"] = len(states)

    info = YAML(typ="safe").load((bag_dir / "metadata.yaml").read_text())
    info = info["rosbag2_bagfile_information"]
    with Reader(bag_dir) as reader:
        out["metadata"] = {
            "message_count": reader.message_count,
            "start_time": reader.start_time,
            "end_time": reader.end_time,
            "duration": reader.duration,
            "storage": info["storage_identifier"],
            "version": info["version"],
            "files": info["relative_file_paths"],
            "file_message_counts": [f["message_count"] for f in info["files"]],
            "ros_distro": reader.ros_distro,
        }
        topics = {}
        for c in reader.connections:
            qos = c.ext.offered_qos_profiles
            topics[c.topic] = {
                "type": c.msgtype,
                "format": c.ext.serialization_format,
                "metadata_count": c.msgcount,
                "qos": [
                    {
                        "history": str(q.history.name).lower(),
                        "depth": q.depth,
                        "reliability": str(q.reliability.name).lower(),
                        "durability": str(q.durability.name).lower(),
                    }
                    for q in qos
                ]
                if isinstance(qos, list)
                else str(qos),
                "decoded": 0,
            }
            # The schema the bag holds for the type, parsed on its own.
            parsed = get_types_from_msg(c.msgdef.data, c.msgtype)
            topics[c.topic]["schema_matches_typestore"] = (
                parsed[c.msgtype] == typestore.fielddefs[c.msgtype]
            )

        state_seqs = []
        bag_states = []
        wrenches = []
        poses = []
        stamp_order = 0
        last_time = 0
        tf_children = set()
        for connection, timestamp, rawdata in reader.messages():
            msg = typestore.deserialize_cdr(rawdata, connection.msgtype)
            topics[connection.topic]["decoded"] += 1
            if timestamp < last_time:
                stamp_order += 1
            last_time = timestamp
            leaf = connection.topic.rsplit("/", 1)[-1]
            if connection.topic.endswith("/robot_state"):
                state_seqs.append(msg.seq)
                bag_states.append((timestamp, msg))
            elif leaf == "wrench":
                wrenches.append((timestamp, msg))
            elif leaf == "tcp_pose":
                poses.append((timestamp, msg))
            elif connection.topic == "/tf":
                for t in msg.transforms:
                    tf_children.add(t.child_frame_id)

    # One wrench, one pose and one state per recorded state, in order: each against the
    # recorded JSON state, and all three of a cycle on the state's stamp.
    wrong = {"wrench": 0, "tcp_pose": 0, "robot_state": 0, "stamps": 0, "stamp_order": stamp_order}
    for rec, (t_state, state), (t_wrench, wrench), (t_pose, pose) in zip(
        states, bag_states, wrenches, poses
    ):
        if (
            rec["seq"] != state.seq
            or rec["stamp_ns"] != state.stamp_ns
            or rec["status"] != state.status
            # The JSON form says "none" as -1, the message as the largest uint64.
            or rec["applied_command_seq"] % 2**64 != state.applied_command_seq
            or vec(rec["wrench"]["force"]) != xyz(state.wrench.force)
        ):
            wrong["robot_state"] += 1
        if vec(rec["wrench"]["force"]) != xyz(wrench.wrench.force) or vec(
            rec["wrench"]["torque"]
        ) != xyz(wrench.wrench.torque):
            wrong["wrench"] += 1
        if vec(rec["tcp_pose"]["position"]) != xyz(pose.pose.position):
            wrong["tcp_pose"] += 1
        stamps = {t_state, t_wrench, t_pose, stamp_ns(state.header), stamp_ns(wrench.header)}
        if len(stamps) != 1 or t_state - bag_states[0][0] != rec["stamp_ns"] - states[0]["stamp_ns"]:
            wrong["stamps"] += 1
    samples = {}
    if bag_states:
        mid = len(bag_states) // 2
        samples = {
            "seq": bag_states[mid][1].seq,
            "stamp_ns": bag_states[mid][0],
            "wrench_frame_id": wrenches[mid][1].header.frame_id,
            "force": xyz(wrenches[mid][1].wrench.force),
            "torque": xyz(wrenches[mid][1].wrench.torque),
            "recorded_force": vec(states[mid]["wrench"]["force"]),
        }

    steps = sorted({b - a for a, b in zip(state_seqs, state_seqs[1:])})
    repeats = [
        {"seq": b.seq, "status": b.status, "last": i == len(bag_states) - 1}
        for i, ((_, a), (_, b)) in enumerate(zip(bag_states, bag_states[1:]), start=1)
        if a.seq == b.seq
    ]
    out["topics"] = topics
    out["robot_state_seqs"] = {
        "count": len(state_seqs),
        "first": state_seqs[0] if state_seqs else None,
        "last": state_seqs[-1] if state_seqs else None,
        "distinct_are_0_to_last": sorted(set(state_seqs)) == list(range(max(state_seqs) + 1))
        if state_seqs
        else False,
        "steps": steps,
        "repeats": repeats,
    }
    out["wrong"] = wrong
    out["sample"] = samples
    out["tf_children"] = sorted(tf_children)

    # The storage file itself, with the mcap package.
    storage = bag_dir / out["metadata"]["files"][0]
    with open(storage, "rb") as f:
        mcap_reader = make_reader(f)
        header = mcap_reader.get_header()
        summary = mcap_reader.get_summary()
        out["mcap"] = {
            "profile": header.profile,
            "schema_encodings": sorted({s.encoding for s in summary.schemas.values()}),
            "schema_names": sorted(s.name for s in summary.schemas.values()),
            "message_encodings": sorted({c.message_encoding for c in summary.channels.values()}),
            "channel_metadata_keys": sorted(
                {k for c in summary.channels.values() for k in c.metadata}
            ),
            "metadata_records": [m.name for m in mcap_reader.iter_metadata()],
            "message_count": summary.statistics.message_count,
        }

    json.dump(out, sys.stdout, indent=1, default=str)


if __name__ == "__main__":
    main()
