"""A message's recorded values by dotted name, as the recording's JSON and the CSV export
name them (`tcp_pose.position.x`, `poses.0.orientation.w`)."""

import ctypes


def flatten(message):
    """The recorded leaves of `message` (a ctypes structure of `pushstack.messages`) as a dict.

    Fields the recordings leave out (machine-local stamps, padding) are left out here too; a
    sequence number that means "none" is -1; of a counted array only the valid entries count;
    text is decoded up to its first NUL.
    """
    values = {}
    _walk(message, "", values)
    return values


def _walk(part, prefix, values):
    kind = type(part)
    for name, _ in kind._fields_:
        if name in kind.UNRECORDED:
            continue
        value = getattr(part, name)
        key = prefix + name
        if name in kind.COMPONENTS:
            for axis, component in zip(kind.COMPONENTS[name], value):
                values[f"{key}.{axis}"] = component
        elif name in kind.COUNTED:
            valid = min(getattr(part, kind.COUNTED[name]), len(value))
            for index in range(valid):
                _walk(value[index], f"{key}.{index}.", values)
        elif isinstance(value, ctypes.Structure):
            _walk(value, key + ".", values)
        elif isinstance(value, ctypes.Array) and issubclass(value._type_, ctypes.Structure):
            for index, item in enumerate(value):
                _walk(item, f"{key}.{index}.", values)
        elif isinstance(value, ctypes.Array):
            raw = bytes(value)
            values[key] = raw.split(b"\0", 1)[0].decode("utf-8", errors="replace")
        elif name in kind.SEQ_OR_NONE and value == 2**64 - 1:
            values[key] = -1
        else:
            values[key] = value
