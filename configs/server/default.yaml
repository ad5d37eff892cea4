# `gcs up` with no arguments: the embedded demo scenario.
# The Gestelt setup: a pillar forest with 3 "physical" drones (emulated PX4 over MAVLink, posed by an
# emulated mocap system) and 3 virtual drones; `gcs up --simulated-only` makes the physical ones sim stand-ins.
# Units: metres, seconds, Hz; ENU world frame.
host: 127.0.0.1          # bind address of REST API and viser UI (localhost only)
rest_port: 8000          # REST API (OpenAPI docs at /docs)
viser_port: 8080         # 3D view; moves to the next free port if busy (the real one is printed)
token: null              # bearer token for control actions; null = generate one at start
world: forest            # configs/worlds/<name>.yaml
swarm:
  - {count: 3, kind: physical, vehicle: nuswarm, backend: mavlink}  # emulated PX4 drones (see physical:)
  - {count: 3, kind: virtual, vehicle: nuswarm, backend: sim}
planner: pipeline        # configs/planners/<name>; `direct` is the obstacle-blind test fallback
controller: rpt          # configs/controllers/<name>.yaml
rates: {physics_hz: 500, control_hz: 50, planning_hz: 10, ui_hz: 30}
flight:
  takeoff_height_m: 1.5  # hover height after take-off [m]
  takeoff_speed_m_s: 0.6
  landing_speed_m_s: 0.35
seed: 0
start_spacing_m: 1.0     # start grid in the world's start region [m]
formation_spacing_m: 1.0 # goal grid when several agents share one goal [m]
ui: true
recording:
  enabled: true          # one MCAP file per session (gcs up --no-record turns it off)
  folder: sessions       # sessions/<UTC timestamp>.mcap, relative to the working directory
  path: null             # an explicit file instead
  state_rate_hz: 100     # agent states [Hz], the physics rate decimated
  flush_interval_s: 0.5  # longest time between flushes [s]: about what a crash can lose
physical:                # the mavlink agents (docs/user-guide.md, "Physical agents")
  emulate: true          # start the PX4 emulator + mocap emulator (a child process) on loopback ports
  agents: []             # [{url, system_id, rigid_body}] per agent; empty = system ids 1..N, phys-<i>, url auto
  setpoints: position    # position (SET_POSITION_TARGET_LOCAL_NED) or attitude (SET_ATTITUDE_TARGET)
  attitude_gains: {rpt: rpt_mavlink}  # attitude setpoints: gains with margin for the ~65 ms link delay
  drag_feedforward: true # position setpoints: + nominal rotor drag at the reference velocity (PX4 has no drag model)
  link:
    heartbeat_timeout_s: 2.0   # no HEARTBEAT for this long -> link_lost [s] (PX4 beats at 1 Hz)
    setpoint_rate_hz: 50       # offboard stream [Hz]
    estop_level: kill          # kill = force-disarm, terminate = DO_FLIGHTTERMINATION
    mocap_message: vision_position_estimate  # or odometry
  mocap:
    backend: emulator    # emulator | udp | vicon | optitrack | qualisys | vrpn | mock
    hostname: 127.0.0.1
    port: 0              # UDP pose stream port (0: any free port)
    dropout_hold_s: 0.3  # no pose for this long -> the agent holds, with the reason in its status [s]
    forward_rate_hz: 50  # poses forwarded to each vehicle [Hz] (>= 30)
    emulator: {rate_hz: 100, noise_std_m: 0.0005, latency_s: 0.005, dropout_probability: 0.0, dropout_duration_s: 0.5}
  emulator:
    vehicle: nuswarm_physical  # the higher-fidelity "physical" model the emulated drones fly
    apply_effects: true
    in_process: false    # false: a child process (own CPU, like real drones); true: threads in the server
    startup_timeout_s: 10
