# NUSwarm quadrotor (Gestelt, Table II). Units: SI. Values marked "assumed" are not in the paper.
name: nuswarm
description: NUS 3D-printed micro quadrotor used by Gestelt (3 physical + 3 virtual swarm)
source: "Gestelt, Table II"
mass_kg: 0.195                 # assumed: the paper says "under 0.200 kg with battery"
inertia_kg_m2: [3.9195e-4, 4.0515e-4, 6.3890e-4]
rotor:
  motor_constant: 2.9265e-7    # k_t [N s^2/rad^2]
  moment_constant_m: 0.016178  # k_m [m]
  rotor_drag_coefficient: 2.4193e-5
  rolling_moment_coefficient: 1.0e-6
  max_rot_velocity_rad_s: 2700 # at 5 A continuous
  time_constant_up_s: 0.0125   # assumed (Crazyflie value)
  time_constant_down_s: 0.025  # assumed (Crazyflie value)
  radius_m: 0.032              # assumed: 2.5-inch propellers on a ~120 mm frame
layout:
  type: plus                   # Gestelt eq. 10 is the plus-configuration mixer
  arm_length_m: 0.06           # assumed: ~120 mm motor-to-motor 3D-printed frame
collision_radius_m: 0.10       # assumed: half span plus propeller radius, rounded up
assumed:
  - mass_kg
  - rotor.time_constant_up_s
  - rotor.time_constant_down_s
  - rotor.radius_m
  - layout.arm_length_m
  - collision_radius_m
  - inner_loop
