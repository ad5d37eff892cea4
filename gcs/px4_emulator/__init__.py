"""A PX4-compatible vehicle emulator over MAVLink, for tests, demos and `gcs sitl`.

Hardware that cannot exist here stands behind the same MAVLink interface a real PX4 offers:
emulator.py (the UDP vehicles and their threads), vehicle.py (flight modes, arming, failsafes),
control.py (the PX4-like position controller), telemetry.py (the messages it streams).
"""
