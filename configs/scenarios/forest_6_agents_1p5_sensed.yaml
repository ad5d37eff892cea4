# Gestelt-like cylinder forest planned from what the agents sense (DESIGN §5): as
# forest_6_agents_1p5, but every agent plans on its own log-odds map of what its simulated
# lidar has seen of the virtual world (pipeline map: sensed; unknown space is free). The
# collisions are checked against the true world. Expected: all reach their goals, zero
# collisions. Units: metres, seconds, degrees where the name says so.
name: forest_6_agents_1p5_sensed
description: 6 agents at 1.5 m/s through the seeded forest, planning on their sensed maps
source: "Gestelt §V cylinder forest (3 physical + 3 virtual at 1.5 m/s), perception simulated from the virtual world"
world: forest
vehicle: nuswarm
count: 6
starts: {line_m: [[-9.0, -6.0, 1.5], [-9.0, 6.0, 1.5]]}
goals: {line_m: [[9.0, 6.0, 1.5], [9.0, -6.0, 1.5]]}
planner: pipeline
planner_config:
  max_speed_m_s: 1.5
  max_acceleration_m_s2: 2.0
  map: sensed
  sensing:
    sensor: lidar
    horizontal_rays: 90        # 4 degrees apart [-]
    vertical_rays: 12          # [-]
    vertical_fov_deg: 60.0     # [deg]
    max_range_m: 5.0           # [m]
controller: rpt
dynamics: quadrotor
duration_s: 60.0
rates: {physics_hz: 500.0, control_hz: 50.0, planning_hz: 10.0}
goal_tolerance_m: 0.3
