# Bounded nested-tanh tracking control (APF-3D). Near zero error it is a PD with
# k_p = L1 K1 = 16 1/s^2 and k_d = (L1 + L2) K2 = 6 1/s (omega 4 rad/s, zeta 0.75); the feedback
# correction never exceeds L1 + L2 = 12 m/s^2 per axis.
controller: bounded
outer_bound_m_s2: 8.0         # L1 [m/s^2]
inner_bound_m_s2: 4.0         # L2 [m/s^2]
position_gain_1_m: 2.0        # K1 [1/m]
velocity_gain_s_m: 0.5        # K2 [s/m]
body_rate_feedforward: false  # not in APF-3D (and worse on the circle without drag compensation)
max_tilt_rad: 1.1345          # 65 degrees [rad]
