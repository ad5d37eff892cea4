# RPT gains for physical agents flown with attitude setpoints over MAVLink (physical.setpoints: attitude).
# Their loop closes through mocap, the GCS control tick, the setpoint stream and the autopilot: about
# 65 ms of delay in the emulated rig, the twin's own 30 ms command latency included (docs/architecture.md,
# "Physical agents"). rpt.yaml (eps 0.2: velocity gain 13.5 1/s) oscillates from ~20 ms of extra delay
# on the nominal model; eps 0.4 halves every pole (xy 0.75, 1.3, 4.7 rad/s) and stays stable to ~130 ms
# on the nuswarm_physical twin (offline, 50 Hz control), twice what the rig measures.
controller: rpt
xy:
  omega_n: 1.0        # [rad/s] at eps = 1
  zeta: 1.2           # [-]
  k_i: 0.3            # [rad/s] at eps = 1
  eps: 0.4            # [-]
z:
  omega_n: 1.0        # [rad/s]
  zeta: 1.0           # [-]
  k_i: 0.3            # [rad/s]
  eps: 0.4            # [-]
integral_limit_m_s2: 3.0      # anti-windup: |F_I * integral| per axis [m/s^2]
drag_compensation: true       # add R_r D R_r^T V_r (Gestelt eq. 4)
drag_coefficients_1_s: null   # (d_x, d_y) [1/s]; null = the nominal vehicle's
drag_thrust_scaling: false
body_rate_feedforward: true
max_tilt_rad: 0.7854          # 45 degrees [rad]: PX4's MPC_TILTMAX_AIR, what the vehicle would allow itself
