# Gestelt-like cylinder forest (DESIGN §5): 6 NUSwarm agents at 1.5 m/s on the full
# simulator with RPT cross the seeded forest from west to east; the goal order is
# reversed so the paths cross in the middle (inter-agent avoidance is exercised).
# Expected: all reach their goals, zero collisions. Units: metres, seconds.
name: forest_6_agents_1p5
description: 6 agents at 1.5 m/s through the seeded forest, crossing paths
source: "Gestelt §V cylinder forest demonstration (3 physical + 3 virtual at 1.5 m/s)"
world: forest
vehicle: nuswarm
count: 6
starts: {line_m: [[-9.0, -6.0, 1.5], [-9.0, 6.0, 1.5]]}
goals: {line_m: [[9.0, 6.0, 1.5], [9.0, -6.0, 1.5]]}
planner: pipeline
planner_config: {max_speed_m_s: 1.5, max_acceleration_m_s2: 2.0}
controller: rpt
dynamics: quadrotor
duration_s: 60.0
rates: {physics_hz: 500.0, control_hz: 50.0, planning_hz: 10.0}
goal_tolerance_m: 0.3
