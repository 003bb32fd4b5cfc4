# The order to start one action.
# Generated from the stack's description of ActionCommand: do not edit.

std_msgs/Header header

uint64 seq  # Action number, +1 per action, from 1

uint32 KIND_IDLE=0
uint32 KIND_REACH=1
uint32 KIND_TRANSLATE=2
uint32 KIND_PUSH=3
uint32 KIND_DISCONNECT=4
uint32 KIND_RAISE=5
uint32 KIND_REORIENT=6
uint32 kind  # Action code

uint32 FLAGS_ALIGN=1  # Torque-based alignment enabled
uint32 flags  # Action flag bits

pushstack_msgs/ActionParams params  # Parameters of the action
