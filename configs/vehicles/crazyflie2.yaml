# Crazyflie 2.0 with the literature parameters used by EPFL-flock (Table 2). Units: SI.
# EPFL-flock found these make PX4 fail to take off and leave a large steady-state velocity
# error: keep them as published, the gap tool is meant to expose that.
name: crazyflie2
description: Bitcraze Crazyflie 2.0, literature parameters (EPFL-flock Table 2)
source: "EPFL-flock, Table 2"
mass_kg: 0.027                 # alternative in the report: 0.028
inertia_kg_m2: [1.66e-5, 1.66e-5, 2.93e-5]
rotor:
  motor_constant: 9.80e-8      # alternatives in the report: 9.09e-8, 1.28e-8
  moment_constant_m: 5.96e-3
  rotor_drag_coefficient: 8.06e-5
  rolling_moment_coefficient: 1.0e-6
  max_rot_velocity_rad_s: 2618
  time_constant_up_s: 0.0125
  time_constant_down_s: 0.025
  radius_m: 0.0225
layout:
  type: x
  arm_length_m: 0.046
collision_radius_m: 0.07       # assumed: half span (0.046 m) plus propeller radius, rounded up
assumed:
  - collision_radius_m
  - inner_loop
