"""PX4 over MAVLink (pymavlink): frames, connections, telemetry, commands, setpoints, and a PX4-like emulator.

`gcs.mavlink_link.frames` is the only module that converts between our ENU/FLU frames and
MAVLink's NED/FRD. Importing `gcs.mavlink_link.protocol` selects MAVLink 2 before
pymavlink is loaded.
"""
