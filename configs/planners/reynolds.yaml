# Reynolds leader-follower swarm (IGCSF, DESIGN §4): followers steer by separation,
# cohesion and migration towards the leader, acting on neighbour states delayed by delay_s.
planner: reynolds
leader: 0                  # agent id of the leader [-]
r_max_m: 3.0               # neighbourhood radius [m]
k_sep: 0.5                 # separation gain [m^2/s]
k_coh: 0.15                # cohesion gain [1/s]
k_mig: 0.8                 # migration gain [m/s]
delay_s: 0.15              # communication delay of the neighbour states [s] (IGCSF: 0.15, 0.3)
leader_speed_m_s: 1.0      # leader cruise speed towards its goal [m/s]
slowdown_radius_m: 2.0     # leader slows down linearly within this distance of the goal [m]
max_speed_m_s: 2.0         # velocity command limit [m/s]
goal_tolerance_m: 0.3      # REACHED when the leader is this close to its goal [m]
history_s: 2.0             # state history kept for the delay [s]
