# 3DR Iris as in the PX4 Gazebo (classic) model. Units: SI.
name: iris
description: 3DR Iris, PX4 Gazebo classic model parameters
source: "PX4 Gazebo iris.sdf (DESIGN §2)"
mass_kg: 1.5
inertia_kg_m2: [0.029125, 0.029125, 0.055225]
rotor:
  motor_constant: 5.84e-6      # newer PX4 models: 8.54858e-6
  moment_constant_m: 0.06
  rotor_drag_coefficient: 1.75e-4
  rolling_moment_coefficient: 1.0e-6
  max_rot_velocity_rad_s: 1100
  time_constant_up_s: 0.0125
  time_constant_down_s: 0.025
  radius_m: 0.128              # 10-inch propellers
layout:
  type: custom                 # arms 0.13 m along x, 0.22 m along y (PX4 iris.sdf rotor poses)
  rotors:
    - {x_m: 0.13, y_m: -0.22, direction: -1}   # front right, counter-clockwise
    - {x_m: -0.13, y_m: 0.22, direction: -1}   # back left, counter-clockwise
    - {x_m: 0.13, y_m: 0.22, direction: 1}     # front left, clockwise
    - {x_m: -0.13, y_m: -0.22, direction: 1}   # back right, clockwise
collision_radius_m: 0.339      # EPFL-flock: 0.739 m pillar threshold minus the 0.4 m pillar radius
assumed:
  - inner_loop
