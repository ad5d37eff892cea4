# EPFL-flock single-pillar scenario (DESIGN §4.1, report Tables 4 and 7): three Iris drones,
# start centroid (0, 1, 5), target 200 m along +x, pillar r = 0.4 m at (10, 1, 5); collision
# when a centre comes within 0.739 m of the pillar axis (0.4 m + Iris collision radius 0.339 m).
# Table 7 parameters with the gamma agent and zero z velocity command: expected to pass
# (report: 0.829 m) and regroup at d = 2.0 m. Dynamics: ideal point mass tracking the
# velocity command (see docs/architecture.md, Planning). Units: metres, seconds.
name: epfl_pillar_table7
description: 3 drones past one pillar, Olfati-Saber flocking with gamma agent (Table 7)
source: "EPFL-flock Tables 4 and 7"
world: epfl_pillar
vehicle: iris
count: 3
starts: {points_m: [[1.0, 0.423, 5.0], [-1.0, 0.423, 5.0], [0.0, 2.155, 5.0]]}
goals: {points_m: [[200.0, 1.0, 5.0], [200.0, 1.0, 5.0], [200.0, 1.0, 5.0]]}
planner: olfati_saber
planner_config:
  perception_radius_m: 10.0
  max_agents: 10
  v_migration_m_s: 2.0
  c_vm: 5.0
  a: 1.0
  b: 5.0
  d_m: 2.0
  delta: 0.2
  k: 1.0
  r_m: 10.0
  r0_m: 4.0
  c_pm_obs: 10.0
  gamma: true
  zero_z_velocity: true
# bump_on: action = Olfati-Saber's phi_alpha = rho(z/r) psi'(z); with DESIGN §4.1's literal
# d/dz[rho psi] the term -rho' psi / r is repulsive between 5.6 and 9.9 m and a split flock
# settles ~8.5 m apart instead of regrouping (see docs/architecture.md, Planning).
  bump_on: action
# PX4 offboard velocity control as in EPFL-flock: first-order velocity loop (tau 2 s; the
# report's Iris took ~20 s to settle a step), acceleration limited to 3 m/s^2.
dynamics: point_mass
point_mass: {mode: velocity_lag, velocity_time_constant_s: 2.0, max_acceleration_m_s2: 3.0}
duration_s: 100.0
stop_when_all_reached: false
