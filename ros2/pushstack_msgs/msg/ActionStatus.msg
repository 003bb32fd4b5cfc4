# The start or end of an action.
# Generated from the stack's description of ActionStatus: do not edit.

std_msgs/Header header

uint64 action_seq  # seq of the action reported on
uint64 state_seq  # seq of the state at which it happened

uint32 OUTCOME_STARTED=0
uint32 OUTCOME_DONE=1
uint32 OUTCOME_FAILED=2
uint32 outcome  # Outcome code

uint32 REASON_NOT_ENDED=0
uint32 REASON_SUPPORT_CONTACT=1
uint32 REASON_OBJECT_CONTACT=2
uint32 REASON_PUSH_DISTANCE_REACHED=3
uint32 REASON_CONTACT_RELEASED=4
uint32 REASON_OBJECT_CONTACT_LOST=5
uint32 REASON_TIMEOUT=6
uint32 REASON_INVALID_OR_STALE_STATE_INPUT=7
uint32 REASON_HEIGHT_REACHED=8
uint32 REASON_ANGLE_REACHED=9
uint32 reason  # End reason code

float64 max_force  # Largest |F| during the action, N
float64 max_torque_z  # Largest |tau_z| during the action, N·m
float64 travelled  # Distance travelled in the plane, m
uint32 align_switches  # Times the alignment switched between resting and sliding
string detail  # What exactly went wrong, for failures (may be empty)
