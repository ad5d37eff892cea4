# Emulated "physical" NUSwarm twin: the nominal NUSwarm model (nuswarm.yaml) with unmodelled effects
# switched on, flown by the PX4-compatible emulator (`gcs sitl`) so physical agents differ from their
# virtual twins the way real ones do (DESIGN §7). The effect values are assumptions, not measurements.
name: nuswarm_physical
description: emulated physical NUSwarm (nominal model + rotor drag, 7% thrust loss, 30 ms command latency)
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
effects:
  rotor_drag: {dx: 0.35, dy: 0.35, dz: 0.05}  # [1/s] linear body-frame drag, assumed
  thrust_scale: {k: 0.93}                       # applied / commanded thrust (worn props, sagging pack), assumed
  latency: {delay: 0.03}                        # [s] command latency of the real link and ESCs, assumed
assumed:
  - effects
  - mass_kg
  - rotor.time_constant_up_s
  - rotor.time_constant_down_s
  - rotor.radius_m
  - layout.arm_length_m
  - collision_radius_m
  - inner_loop
