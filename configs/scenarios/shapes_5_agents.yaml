# PD-shapes (DESIGN §4): five agents fly a triangle, a circle, a rhombus, an ellipse (and a
# second circle) and return home, 28 s, on the full simulator with the PD controller at
# 20 Hz (560 control iterations of 50 ms as in the paper). Expected: every agent back home,
# never closer than the 0.5 m safety distance. Units: metres, seconds.
name: shapes_5_agents
description: 5 agents on closed geometric shapes with a seeded collision-free assignment
source: "PD-shapes (2023): five micro-UAVs, 28 s, 50 ms control period"
world: empty
vehicle: nuswarm
count: 5
starts: {line_m: [[-5.0, -4.0, 1.0], [-5.0, 4.0, 1.0]]}
planner: shapes
controller: pd
dynamics: quadrotor
duration_s: 28.0
rates: {physics_hz: 500.0, control_hz: 20.0, planning_hz: 10.0}
seed: 3
stop_when_all_reached: false
