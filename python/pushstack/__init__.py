"""Python access to a pushstack run.

- `pushstack.Live(instance)` subscribes to a running stack's topics through iceoryx2's Python
  package; messages arrive as the ctypes structures of `pushstack.messages`.
- `pushstack.load_recording(path)` loads an MCAP recording into one pandas data frame per
  topic, with the columns the recording and `supervisor csv` name (`tcp_pose.position.x`).
- `pushstack.flatten(message)` gives a live message's values under those same names.
"""

from . import _layouts as messages
from .flat import flatten
from .live import Live
from .recording import Recording, load_recording

__all__ = ["Live", "Recording", "flatten", "load_recording", "messages"]
