# Geometric SE(3) control (Lee et al. 2010, IGCSF), gains for IGCSF's reference vehicle
# (1 kg, J = diag(0.0081, 0.0081, 0.0142) kg m^2), scaled by m / m_ref and per axis by J / J_ref to
# the vehicle flown, which keeps the closed-loop poles.
# IGCSF's own gains (k_p 2, k_v 2, k_R 0.4, k_w 0.08; preset `geometric_igcsf`) are too soft for the
# simulated NUSwarm: its rotor rolling moment (~0.03 N m at 4.5 m/s) exceeds k_R x 1 rad after scaling
# (0.019 N m/rad), so they diverge on the Gestelt circle. These were tuned on the circle at 50 Hz:
# position poles omega 5 rad/s, zeta 0.9 (k_p/m 25 1/s^2, k_v/m 9 1/s); attitude omega 27 rad/s,
# zeta 0.7 (k_R/J 740 1/s^2, k_w/J 37 1/s).
controller: geometric
position_gain_n_m: 25.0      # k_p [N/m] for the reference vehicle
velocity_gain_n_s_m: 9.0     # k_v [N s/m]
attitude_gain_n_m_rad: 6.0   # k_R [N m/rad]
rate_gain_n_m_s_rad: 0.3     # k_w [N m s/rad]
reference_mass_kg: 1.0       # m_ref [kg]
reference_inertia_kg_m2: [0.0081, 0.0081, 0.0142]  # J_ref [kg m^2]
max_tilt_rad: 1.1345         # 65 degrees [rad]
