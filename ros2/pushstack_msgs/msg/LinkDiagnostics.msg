# Health of the robot link.
# Generated from the stack's description of LinkDiagnostics: do not edit.

std_msgs/Header header

uint64 seq  # seq of the robot state of the same cycle
uint64 stamp_ns  # Driver time, ns since the driver started
uint32 state  # Interface state (FRI: 1 monitor, 2 command)
uint32 quality  # Link quality (FRI: 0 unacceptable .. 3 perfect)
float64 answer_rate  # Fraction of the last 100 packets answered in time
float64 latency  # Mean answer latency, s
float64 jitter  # Latency jitter, s
uint64 misses  # Packets missed since the link came up
uint64 malformed  # Datagrams that failed to decode
uint64 foreign  # Datagrams from hosts other than the robot controller, dropped
uint64 commands_missed  # Cycles held for want of a fresh command
geometry_msgs/Pose commanded_tcp  # TCP commanded this cycle, world frame (the mirrored one while not commanding)
uint32 last_fallback  # Why command mode was last left (0: never)
