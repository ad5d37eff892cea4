"""PX4 over MAVLink (pymavlink): connections, telemetry, commands, setpoints, the link and its backend.

protocol.py (MAVLink 2, PX4 modes), connection.py (sockets and streams, one reader thread
each), telemetry.py (messages -> `VehicleSnapshot`), commands.py (COMMAND_LONG with ACKs and
retries), setpoints.py (outgoing setpoint and mocap messages), events.py (`LinkEvent`),
offboard.py (the offboard sequence), scheduler.py (`RealTimeLoop`), link.py (`MavlinkLink`,
which joins them) and backend.py (`MavlinkBackend`, the agent-backend interface).
`gcs.frames` is the only module that converts between our ENU/FLU frames and MAVLink's
NED/FRD; the PX4-compatible emulator is its own room, `gcs.px4_emulator`. Importing
`gcs.mavlink_link.protocol` selects MAVLink 2 before pymavlink is loaded.
"""
