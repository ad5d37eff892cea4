# EPFL-flock single-pillar scenario with the Table 5 parameters (c_pm_obs = 100, c_vm = 20,
# v_migration 4 m/s, d = 1.0 m, r0 = 5 m) and no gamma agent: the report's drones hit the
# pillar (min 0.642 m from the axis, threshold 0.739 m). Same start, target and dynamics as
# epfl_pillar_table7. Units: metres, seconds.
name: epfl_pillar_table5
description: 3 drones into one pillar, Olfati-Saber flocking without gamma agent (Table 5)
source: "EPFL-flock Tables 4 and 5"
world: epfl_pillar
vehicle: iris
count: 3
starts: {points_m: [[1.0, 0.423, 5.0], [-1.0, 0.423, 5.0], [0.0, 2.155, 5.0]]}
goals: {points_m: [[200.0, 1.0, 5.0], [200.0, 1.0, 5.0], [200.0, 1.0, 5.0]]}
planner: olfati_saber
planner_config:
  perception_radius_m: 10.0
  max_agents: 10
  v_migration_m_s: 4.0
  c_vm: 20.0
  a: 1.0
  b: 5.0
  d_m: 1.0
  delta: 0.2
  k: 1.0
  r_m: 10.0
  r0_m: 5.0
  c_pm_obs: 100.0
  gamma: false
  zero_z_velocity: false
# bump_on: action = Olfati-Saber's phi_alpha = rho(z/r) psi'(z); with DESIGN §4.1's literal
# d/dz[rho psi] the term -rho' psi / r is repulsive between 5.6 and 9.9 m and a split flock
# settles ~8.5 m apart instead of regrouping (see docs/architecture.md, Planning).
  bump_on: action
# PX4 offboard velocity control as in EPFL-flock: first-order velocity loop (tau 2 s; the
# report's Iris took ~20 s to settle a step), acceleration limited to 3 m/s^2.
dynamics: point_mass
point_mass: {mode: velocity_lag, velocity_time_constant_s: 2.0, max_acceleration_m_s2: 3.0}
duration_s: 40.0
stop_when_all_reached: false
