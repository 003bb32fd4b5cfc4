# Generated from the stack's description of ProtectiveStop: do not edit.

uint32 AXIS_NONE=0
uint32 AXIS_F_X=1
uint32 AXIS_F_Y=2
uint32 AXIS_F_Z=3
uint32 AXIS_TAU_X=4
uint32 AXIS_TAU_Y=5
uint32 AXIS_TAU_Z=6
uint32 axis  # Wrench axis whose limit was exceeded, 0 if none

float64 value  # Measured value that exceeded the limit
float64 limit  # The limit exceeded, a magnitude
