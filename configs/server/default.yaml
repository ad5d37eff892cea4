# `gcs up` with no arguments: the embedded demo scenario.
# A pillar forest with a mixed swarm: 3 simulated stand-ins for physical drones + 3 virtual drones.
# Units: metres, seconds, Hz; ENU world frame.
host: 127.0.0.1          # bind address of REST API and viser UI (localhost only)
rest_port: 8000          # REST API (OpenAPI docs at /docs)
viser_port: 8080         # 3D view; moves to the next free port if busy (the real one is printed)
token: null              # bearer token for control actions; null = generate one at start
world: forest            # configs/worlds/<name>.yaml
swarm:
  - {count: 3, kind: physical, vehicle: nuswarm, backend: sim}   # stand-ins for physical drones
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
