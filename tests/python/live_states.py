"""The Python package's live subscriber against a running stack: print the first COUNT robot
states it reads, flattened, as JSON lines.

usage: live_states.py INSTANCE COUNT TIMEOUT_S
"""

import json
import sys
import time

import pushstack


def main(instance, count, timeout):
    deadline = time.monotonic() + timeout
    with pushstack.Live(instance) as live:
        states = live.subscribe("robot_state", buffer=pushstack.messages.MAX_BUFFER, timeout=timeout)
        read = 0
        while read < count and time.monotonic() < deadline:
            state = states.wait(timeout=max(0.0, deadline - time.monotonic()))
            if state is None:
                break
            print(json.dumps(pushstack.flatten(state)), flush=True)
            read += 1


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), float(sys.argv[3]))
