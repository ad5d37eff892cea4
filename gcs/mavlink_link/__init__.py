"""PX4 over MAVLink (pymavlink): connections, telemetry, commands, setpoints, the link and its backend.

`gcs.frames` is the only module that converts between our ENU/FLU frames and MAVLink's
NED/FRD; the PX4-compatible emulator is its own room, `gcs.px4_emulator`. Importing
`gcs.mavlink_link.protocol` selects MAVLink 2 before pymavlink is loaded.
"""
