# EPFL-flock Table 4 scenario: one pillar of radius 0.4 m and length 20 m at (10, 1, 5).
# The report gives the pillar's centre and length; we read "length 20 m centred at z = 5"
# literally, so the pillar spans z = -5 .. 15 m: it reaches below the ground (the part
# under z = 0 is outside the bounds and never matters) and well above the flight height,
# so drones flying at z = 5 m always meet its side. Collision threshold in the report:
# 0.739 m from the axis (pillar radius + Iris collision radius 0.339 m).
# Units: metres, ENU world frame.
name: epfl_pillar
description: single pillar r = 0.4 m at (10, 1), start centroid (0, 1, 5), target (200, 1, 5)
source: "EPFL-flock, Table 4"
bounds: {min_m: [-10.0, -20.0, 0.0], max_m: [210.0, 22.0, 15.0]}
start_region: {min_m: [-5.0, -4.0, 3.0], max_m: [5.0, 6.0, 7.0]}
goal_region: {min_m: [195.0, -4.0, 3.0], max_m: [205.0, 6.0, 7.0]}
obstacles:
  - {type: cylinder, center_m: [10.0, 1.0], radius_m: 0.4, z_min_m: -5.0, z_max_m: 15.0}
