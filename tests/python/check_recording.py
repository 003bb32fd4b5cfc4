"""An independent reader of a recording: the `mcap` package and Foxglove's protobuf schemas as
the file itself carries them (`mcap-protobuf-support` builds the message classes from the
recorded FileDescriptorSets). Prints one JSON object with what it found.

usage: check_recording.py RECORDING
"""

import json
import sys

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory


def main(path):
    found = {
        "channels": {},
        "messages": {},
        "log_times": {},
        "attachments": {},
        "metadata": {},
        "scene_ids": [],
        "force_arrows": 0,
        "frames": [],
        "frames_timestamps_match": True,
        "states_after_views": 0,
    }
    with open(path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for channel in summary.channels.values():
            schema = summary.schemas[channel.schema_id]
            found["channels"][channel.topic] = {
                "schema": schema.name,
                "schema_encoding": schema.encoding,
                "message_encoding": channel.message_encoding,
            }
        frames = set()
        for schema, channel, message, decoded in reader.iter_decoded_messages(
            topics=["/pushstack/scene", "/pushstack/transforms"]
        ):
            topic = channel.topic
            found["messages"][topic] = found["messages"].get(topic, 0) + 1
            times = found["log_times"].setdefault(topic, [])
            times.append(message.log_time)
            if topic == "/pushstack/scene":
                for entity in decoded.entities:
                    if entity.id not in found["scene_ids"]:
                        found["scene_ids"].append(entity.id)
                    if entity.id == "force":
                        found["force_arrows"] += len(entity.arrows)
            else:
                for transform in decoded.transforms:
                    frames.add((transform.parent_frame_id, transform.child_frame_id))
                    stamp = transform.timestamp.seconds * 10**9 + transform.timestamp.nanos
                    if stamp != message.log_time:
                        found["frames_timestamps_match"] = False
        found["frames"] = sorted(frames)
        # The JSON topics: count and log times only.
        for schema, channel, message in reader.iter_messages(topics=["/pushstack/robot_state"]):
            found["messages"]["/pushstack/robot_state"] = (
                found["messages"].get("/pushstack/robot_state", 0) + 1
            )
            times = found["log_times"].setdefault("/pushstack/robot_state", [])
            times.append(message.log_time)
            state = json.loads(message.data)
            if len(times) == 1:
                found["first_state"] = state
            found["last_state"] = state
        for attachment in reader.iter_attachments():
            found["attachments"][attachment.name] = {
                "media_type": attachment.media_type,
                "text": attachment.data.decode("utf-8"),
            }
        for record in reader.iter_metadata():
            found["metadata"][record.name] = dict(record.metadata)
    # Log times: only the first and last of each topic, and whether they never go back.
    for topic, times in list(found["log_times"].items()):
        found["log_times"][topic] = {
            "first": times[0],
            "last": times[-1],
            "monotonic": all(a <= b for a, b in zip(times, times[1:])),
        }
    print(json.dumps(found))


if __name__ == "__main__":
    main(sys.argv[1])
