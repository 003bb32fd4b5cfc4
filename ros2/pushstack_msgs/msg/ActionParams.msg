# Generated from the stack's description of ActionParams: do not edit.

float64 speed  # Nominal speed of the main motion, m/s (reorient: rad/s)
float64 end_force  # Force that ends the action, N
float64 distance  # Distance that ends the action, m (reorient: rad)
float64 push_force  # Admittance force reference along the push axis, N
float64 push_damping  # Admittance damping along the push axis, N·s/m
float64 support_force  # Support force kept along z, N
float64 support_damping  # Admittance damping along z, N·s/m
float64 align_gain  # Alignment gain k in v = -k tau_z, (m/s)/(N·m)
float64 align_rate  # Alignment rate r in v = -r tau_z / F_y, 1/s (0: the fixed gain)
float64 align_speed_limit  # Limit on the alignment speed, m/s
float64 lost_force  # Force below which contact counts as lost, N
float64 lost_time  # How long contact may stay lost, s
float64 regulation_lever  # Lever arm at which the push stops, m
float64 align_deadband  # Alignment deadband as a lever arm, m
float64 yaw_amplitude  # Curved-gripper emulation: amplitude (open loop) or limit (closed loop) of omega_z, rad/s
float64 yaw_frequency  # Curved-gripper emulation, open loop: frequency, Hz
float64 yaw_gain  # Curved-gripper emulation, closed loop: gain k_z, (rad/s)/(N·m)
float64 calibration_time  # Sensor calibration at the start of the action, s (0: none)
float64 timeout  # Plant time after which the action fails, s
float64 wrench_filter_hz  # Cut-off of the controller's wrench low-pass, Hz (0: unfiltered)
