# Geometric SE(3) control with IGCSF's published gains for its 1 kg vehicle
# (J = diag(0.0081, 0.0081, 0.0142) kg m^2, arm 0.2275 m), scaled by m / m_ref and J / J_ref.
# Use: make_controller("geometric", params, "geometric_igcsf").
controller: geometric
position_gain_n_m: 2.0       # k_p [N/m]
velocity_gain_n_s_m: 2.0     # k_v [N s/m]
attitude_gain_n_m_rad: 0.4   # k_R [N m/rad]
rate_gain_n_m_s_rad: 0.08    # k_w [N m s/rad]
reference_mass_kg: 1.0       # m_ref [kg]
reference_inertia_kg_m2: [0.0081, 0.0081, 0.0142]  # J_ref [kg m^2]
max_tilt_rad: 1.1345         # 65 degrees [rad]
