# Gestelt pipeline (DESIGN §4): A* on the inflated voxel grid -> shortcut -> safe flight
# corridor (axis-aligned boxes) -> minimum-jerk back-end; EGO-Swarm-style checks against the
# other agents' broadcast trajectories, priorities by agent id. Units in the field names.
planner: pipeline
resolution_m: 0.2              # grid cell edge [m]
safety_margin_m: 0.25          # inflation beyond the largest agent radius [m] (>= half a cell diagonal)
min_altitude_m: 0.3            # cells below this height are ground [m]
clearance_weight: 0.0          # A* cost x (1 + w) at zero clearance beyond the inflation [-] (0: shortest path; >0 is ~3-10x slower)
clearance_reference_m: 0.6     # clearance beyond the inflation where the extra cost vanishes [m]
max_speed_m_s: 2.0             # back-end speed limit [m/s]
max_acceleration_m_s2: 3.0     # back-end acceleration limit [m/s^2]
time_factor: 1.3               # stretch of the trapezoid time allocation [-]
corridor_growth_m: 1.0         # how far a corridor box may grow beyond its seed [m]
max_expansions: 150000         # A* budget [cells]
heuristic_weight: 1.2          # A* f = g + w h [-]: 1 optimal; 1.2 (cost <= 1.2x optimal, ~30x fewer expansions) meets the replan-time target (docs/architecture.md)
goal_tolerance_m: 0.2          # REACHED within this distance [m]
stray_threshold_m: 1.0         # replan from the measured state beyond this tracking error [m]
inter_agent_margin_m: 0.3      # added to r_i + r_j in trajectory conflict checks [m]
conflict_horizon_s: 4.0        # how far ahead trajectories are compared [s]
conflict_dt_s: 0.1             # sampling step of the comparison [s]
retime_factors: [1.5, 2.2]     # slower re-timings tried before a detour [-]
yield_window_s: 1.0            # also avoid higher-id agents this far ahead [s] (they cannot dodge at once)
detour: true                   # replan around the conflicting agent's predicted positions
retry_interval_s: 1.0          # NO_PATH / stopped agents retry this often [s]
map: world                     # world: plan on the known world; sensed: each agent on its own log-odds map of what its sensor saw (docs/architecture.md)
sensing:                       # the sensor of map: sensed (held level, turned by the agent's yaw; map voxels = planning cells)
  sensor: lidar                # lidar | depth_camera
  horizontal_rays: 90          # azimuths (lidar) or image columns (camera) [-]
  vertical_rays: 12            # elevations (lidar) or image rows (camera) [-]
  horizontal_fov_deg: 360.0    # [deg] (a depth camera needs < 180)
  vertical_fov_deg: 60.0       # [deg]
  max_range_m: 5.0             # [m]
  range_noise_std_m: 0.0       # Gaussian noise of hit ranges [m], seeded
