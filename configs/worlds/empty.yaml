# No obstacles: for controller tests and free-flight demos. Units: metres, ENU world frame.
name: empty
description: 20 x 20 x 4 m of free space
bounds: {min_m: [-10.0, -10.0, 0.0], max_m: [10.0, 10.0, 4.0]}
start_region: {min_m: [-10.0, -8.0, 0.0], max_m: [-8.0, 8.0, 3.0]}
goal_region: {min_m: [8.0, -8.0, 0.0], max_m: [10.0, 8.0, 3.0]}
