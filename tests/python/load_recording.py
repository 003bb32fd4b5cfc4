"""The Python package's recording loader: print, as JSON, each topic's rows and columns and
the robot states' values of a few columns, for the test to compare with the Rust reader.

usage: load_recording.py RECORDING
"""

import json
import sys

import pushstack

COLUMNS = ["seq", "stamp_ns", "time_s", "tcp_pose.position.x", "wrench.force.y", "log_time_ns"]


def main(path):
    recording = pushstack.load_recording(path)
    states = recording["robot_state"]
    found = {
        "instance": recording.instance,
        "task": recording.task,
        "rows": {topic: len(frame) for topic, frame in recording.frames.items()},
        "states": {column: states[column].tolist() for column in COLUMNS},
        "command_time_s": recording["twist_command"]["time_s"].tolist(),
        "columns": list(states.columns),
    }
    print(json.dumps(found))


if __name__ == "__main__":
    main(sys.argv[1])
