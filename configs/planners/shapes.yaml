# Geometric formation shapes (PD-shapes, DESIGN §4): each agent flies from its home to one
# closed shape, around it counter-clockwise and home again. Assignment of shapes to agents
# and launch order are drawn at random (seeded) until no two agents come closer than the
# safety distance. Lengths in metres, ENU; the shapes sit east of the homes.
planner: shapes
shapes:
  - {kind: triangle, center_m: [3.0, -6.0, 1.0], a_m: 1.1}             # circumradius [m]
  - {kind: circle,   center_m: [3.0, -3.0, 1.0], a_m: 1.1}             # radius [m]
  - {kind: rhombus,  center_m: [3.0,  0.0, 1.0], a_m: 1.1, b_m: 0.9}   # half diagonals [m]
  - {kind: ellipse,  center_m: [3.0,  3.0, 1.0], a_m: 1.3, b_m: 0.9}   # semi-axes [m]
  - {kind: circle,   center_m: [3.0,  6.0, 1.0], a_m: 1.1}
speed_m_s: 1.6            # cruise speed along the route [m/s]
acceleration_m_s2: 2.5    # tangential and centripetal limit [m/s^2]
launch_interval_s: 0.8    # delay between consecutive launches [s]
corner_fraction: 0.3      # f of the spatial-arc corner smoothing [-]
safety_distance_m: 0.5    # smallest planned centre-to-centre distance [m]
max_draws: 200            # random assignments tried before NO_PATH
