# What the plant measured in one cycle.
# Generated from the stack's description of RobotState: do not edit.

std_msgs/Header header

uint64 seq  # Cycle number, +1 per cycle
uint64 stamp_ns  # Plant time, ns since the plant started
geometry_msgs/Pose tcp_pose  # Tool centre point in the world frame
geometry_msgs/Twist tcp_twist  # Velocity of the TCP in the world frame
geometry_msgs/Wrench wrench  # Wrench the environment applies to the tool, in wrench_frame

uint32 WRENCH_FRAME_WORLD=0
uint32 WRENCH_FRAME_TOOL=1
uint32 wrench_frame  # Frame code

uint32 STATUS_HOLDING=1  # Held still instead of a command
uint32 STATUS_COMMAND_STALE=2  # Newest command too old or missing
uint32 STATUS_COMMAND_REJECTED=4  # Newest command rejected
uint32 STATUS_COMMAND_CLAMPED=8  # Newest command clamped to the limits
uint32 STATUS_SIMULATED=16  # The plant is a simulation
uint32 STATUS_SHUTTING_DOWN=32  # The plant's last state
uint32 STATUS_PROTECTIVE_STOP=64  # A protective wrench limit was exceeded; holding still
uint32 STATUS_WORKSPACE_CLAMPED=128  # Command clamped to the workspace box
uint32 STATUS_ANSWER_MISSED=256  # The robot missed the last command and kept its position for a cycle
uint32 status  # Status bits

uint64 APPLIED_COMMAND_SEQ_NONE=18446744073709551615  # none
uint64 applied_command_seq  # seq of the command applied in the previous cycle, -1 if none

uint64 commands_missed  # Cycles held for want of a fresh command
uint64 commands_clamped  # Commands clamped to the limits
uint64 commands_rejected  # Commands rejected as invalid
uint64 workspace_clamped  # Commands clamped to the workspace box
pushstack_msgs/ProtectiveStop protective_stop  # The protective stop in force, if any
