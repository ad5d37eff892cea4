# Olfati-Saber flocking with beta/gamma agents (DESIGN §4.1), defaults = EPFL-flock Table 7
# (three drones pass the pillar with 0.829 m and regroup at d = 2.0 m).
planner: olfati_saber
perception_radius_m: 10.0      # neighbours considered within this range [m]
max_agents: 10                 # at most this many nearest neighbours [-]
v_migration_m_s: 2.0           # migration speed towards the goal [m/s]
c_vm: 5.0                      # migration gain [1/s]
a: 1.0                         # psi shape, 0 < a <= b [-]
b: 5.0
d_m: 2.0                       # lattice spacing d [m]
delta: 0.2                     # bump plateau fraction, in (0, 1) [-]
k: 1.0                         # bump exponent [-]
r_m: 10.0                      # neighbour cut-off r [m]
r0_m: 4.0                      # obstacle range r0 [m]
c_pm_obs: 10.0                 # beta-agent gain [-]
gamma: true                    # add the gamma (rejoin) agent behind each beta agent
lambda_m: 1.0                  # gamma offset from the beta agent along the migration direction [m]
zero_z_velocity: true          # command no vertical velocity (Table 7)
max_speed_m_s: 6.0             # velocity command limit [m/s]
max_acceleration_m_s2: 8.0     # acceleration command limit [m/s^2]
goal_tolerance_m: 1.0          # REACHED within this distance [m]
slowdown_radius_m: 3.0         # migration speed ramps to zero within this distance of the goal [m]
