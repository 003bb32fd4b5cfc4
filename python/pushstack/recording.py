"""Loading a recording into pandas through the `mcap` package.

A recording has one JSON channel per stack topic (`/pushstack/robot_state`, ...) and the 3D
view in Foxglove's protobuf schemas (`/pushstack/scene`, `/pushstack/transforms`), which are
left to Foxglove here. Columns are named as in the recording and in `supervisor csv`
(`tcp_pose.position.x`); every frame also has `log_time_ns` (wall clock, UNIX epoch ns) and,
where the topic has plant time, `time_s` as `supervisor csv` gives it.
"""

import json

import pandas as pd
from mcap.reader import make_reader

from . import _layouts as layouts

TASK_ATTACHMENT = "task.toml"
METADATA_NAME = "pushstack"


class Recording:
    """One recorded run."""

    def __init__(self, frames, task, metadata):
        #: One pandas data frame per stack topic (`robot_state`, ...), in recorded order.
        self.frames = frames
        #: The task of the run (TOML text), if the recording holds it.
        self.task = task
        #: The recording's own metadata: the instance it ran as, how log times are meant.
        self.metadata = metadata

    @property
    def instance(self):
        return self.metadata.get("instance")

    def __getitem__(self, topic):
        return self.frames[topic]


def _plant_time(topic, frame, states):
    """The plant time of each row, s, as `supervisor csv` gives it: a state's own stamp, a
    command's or a report's the stamp of the state it refers to."""
    if topic in ("robot_state", "object_poses", "link_diagnostics", "joint_state"):
        return frame["stamp_ns"] * 1e-9
    key = {"twist_command": "answers_state", "action_status": "state_seq"}.get(topic)
    if key is None or states is None:
        return None
    stamps = states.drop_duplicates("seq", keep="last").set_index("seq")["stamp_ns"]
    return frame[key].map(stamps) * 1e-9


def load_recording(path):
    """The recording at `path` as a `Recording`."""
    rows = {topic: [] for topic in layouts.TOPICS}
    task = None
    metadata = {}
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        for schema, channel, message in reader.iter_messages():
            if not channel.topic.startswith(layouts.RECORDED_PREFIX):
                continue
            topic = channel.topic[len(layouts.RECORDED_PREFIX):]
            if topic not in rows or channel.message_encoding != "json":
                continue
            row = json.loads(message.data)
            row["log_time_ns"] = message.log_time
            rows[topic].append(row)
        for attachment in reader.iter_attachments():
            if attachment.name == TASK_ATTACHMENT:
                task = attachment.data.decode("utf-8")
        for record in reader.iter_metadata():
            if record.name == METADATA_NAME:
                metadata = dict(record.metadata)
    frames = {}
    for topic, messages in rows.items():
        frame = pd.json_normalize(messages, sep=".") if messages else pd.DataFrame()
        frames[topic] = frame
    states = frames["robot_state"] if len(frames["robot_state"]) else None
    for topic, frame in frames.items():
        if len(frame):
            time_s = _plant_time(topic, frame, states)
            if time_s is not None:
                frame.insert(0, "time_s", time_s)
    return Recording(frames, task, metadata)
