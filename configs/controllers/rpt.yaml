# RPT outer loop (Gestelt eq. 4-5), the default controller.
# Error dynamics per axis group: (s + k_i/eps)(s^2 + 2 zeta (omega_n/eps) s + (omega_n/eps)^2).
# Tuned on the NUSwarm model at 50 Hz control (benchmarks/tracking.py): xy poles at 1.5, 2.7 and
# 9.3 rad/s (omega_n/eps = 5 rad/s, zeta 1.2). eps below ~0.18 wins a little on the circle but
# overshoots badly after a 1 m step that saturates the tilt.
controller: rpt
xy:
  omega_n: 1.0        # [rad/s] at eps = 1
  zeta: 1.2           # [-]
  k_i: 0.3            # [rad/s] at eps = 1; 0 removes the integral
  eps: 0.2            # [-]
z:
  omega_n: 1.0        # [rad/s]
  zeta: 1.0           # [-]
  k_i: 0.3            # [rad/s]
  eps: 0.2            # [-]
integral_limit_m_s2: 3.0      # anti-windup: |F_I * integral| per axis [m/s^2]
drag_compensation: true       # add R_r D R_r^T V_r (Gestelt eq. 4)
drag_coefficients_1_s: null   # (d_x, d_y) [1/s]; null = 4 k_drag w_hover / m of the vehicle (NUSwarm: 0.63)
drag_thrust_scaling: false    # scale d by sqrt(|a_r + g e3| / g) (not in Gestelt; ~5% better on the circle)
body_rate_feedforward: true   # body rates from the reference jerk (halves the circle error at 50 Hz)
max_tilt_rad: 1.1345          # 65 degrees [rad]; the circle needs 54
