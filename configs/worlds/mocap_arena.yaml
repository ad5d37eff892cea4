# Indoor motion-capture room of about 10 x 10 x 4 m with virtual obstacles only: the
# physical drones see these through the virtual world, the room itself stays empty.
# The geofence keeps 0.5 m from the walls and 0.5 m below the ceiling, with the corners
# cut (camera tripods stand there). Units: metres, ENU world frame, yaw in degrees.
name: mocap_arena
description: 10 x 10 x 4 m mocap room, four virtual pillars, a turned box and a sphere
source: "typical indoor motion-capture arena (assumed dimensions)"
bounds: {min_m: [-5.0, -5.0, 0.0], max_m: [5.0, 5.0, 4.0]}
geofence:
  type: polygon
  vertices_m:
    - [-3.5, -4.5]
    - [3.5, -4.5]
    - [4.5, -3.5]
    - [4.5, 3.5]
    - [3.5, 4.5]
    - [-3.5, 4.5]
    - [-4.5, 3.5]
    - [-4.5, -3.5]
  z_min_m: 0.0
  z_max_m: 3.5
start_region: {min_m: [-4.0, -2.0, 0.0], max_m: [-3.0, 2.0, 2.0]}
goal_region: {min_m: [3.0, -2.0, 0.0], max_m: [4.0, 2.0, 2.0]}
obstacles:
  - {type: cylinder, center_m: [-1.5, -1.5], radius_m: 0.2, z_min_m: 0.0, z_max_m: 4.0}
  - {type: cylinder, center_m: [-1.5, 1.5], radius_m: 0.2, z_min_m: 0.0, z_max_m: 4.0}
  - {type: cylinder, center_m: [1.5, -1.5], radius_m: 0.2, z_min_m: 0.0, z_max_m: 4.0}
  - {type: cylinder, center_m: [1.5, 1.5], radius_m: 0.2, z_min_m: 0.0, z_max_m: 4.0}
  - {type: box, center_m: [0.0, -3.0, 0.75], size_m: [1.2, 0.4, 1.5], yaw_deg: 30.0}
  - {type: sphere, center_m: [0.0, 3.0, 1.5], radius_m: 0.35}
