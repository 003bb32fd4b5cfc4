# Ground-truth object poses.
# Generated from the stack's description of ObjectPoses: do not edit.

std_msgs/Header header

uint64 seq  # seq of the robot state of the same cycle
uint64 stamp_ns  # Plant time, ns
uint32 count  # Number of objects
geometry_msgs/Pose[<=16] poses  # World-frame poses of the objects, in scene order
