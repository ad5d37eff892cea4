# Default demo world: a seeded pillar forest (Gestelt's cylinder forest, DESIGN §5).
# Agents start in start_region on the west side and fly to goal_region on the east side.
# Units: metres, ENU world frame (x east, y north, z up).
name: forest
description: 20 x 20 m pillar forest, 32 pillars, start west, goal east
source: "Gestelt cylinder-forest demonstration (DESIGN §5); layout generated, seed 7"
bounds: {min_m: [-10.0, -10.0, 0.0], max_m: [10.0, 10.0, 4.0]}
start_region: {min_m: [-10.0, -8.0, 0.0], max_m: [-8.0, 8.0, 3.0]}
goal_region: {min_m: [8.0, -8.0, 0.0], max_m: [10.0, 8.0, 3.0]}
generators:
  - generator: forest
    seed: 7
    area: {min_m: [-10.0, -10.0], max_m: [10.0, 10.0]}
    count: 32
    radius_m: [0.15, 0.3]        # pillar radius range [m]
    height_m: 4.0                # floor to ceiling [m]
    min_gap_m: 1.2               # free space between pillar surfaces [m]
    clear_of_regions_m: 1.0      # no pillar within 1 m of the start and goal regions
