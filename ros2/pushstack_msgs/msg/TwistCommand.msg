# The controller's answer to one state.
# Generated from the stack's description of TwistCommand: do not edit.

std_msgs/Header header

uint64 seq  # Command number, +1 per command
uint64 answers_state  # seq of the state it was computed from
uint64 action_seq  # seq of the action being executed
geometry_msgs/Twist twist  # Desired TCP velocity, in frame

uint32 FRAME_WORLD=0
uint32 FRAME_TOOL=1
uint32 frame  # Frame code

uint32 FLAGS_HOLD=1  # The controller asks the plant to hold still
uint32 flags  # Command flag bits
