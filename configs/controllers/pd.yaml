# PD position control linearised about hover (PD-shapes): small-angle attitude map and
# u1 = m (g + a3). Poles omega 4 rad/s, zeta 0.8. Near hover only: on the 13.5 m/s^2 Gestelt circle
# the small-angle map over-tilts and the thrust ignores the tilt (see benchmarks/tracking.py).
controller: pd
position_gain_1_s2: [16.0, 16.0, 16.0]   # k_p (x, y, z) [1/s^2]
velocity_gain_1_s: [6.4, 6.4, 6.4]       # k_d (x, y, z) [1/s]
thrust_tilt_compensation: false          # true divides u1 by cos(roll) cos(pitch) (not in PD-shapes)
max_tilt_rad: 1.1345                     # 65 degrees [rad]
