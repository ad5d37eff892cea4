"""The station: the core of a running GCS that owns the clock.

The fixed-rate scheduler (physics, control, planning), the one command path
(`CommandDispatcher` -> `Station.execute`, with the e-stop's fast lane), the station's
safety checks, the planner process runner and the manoeuvre runner. It drives agents
through the `gcs.agents` interface and knows no adapter (MAVLink, mocap, HTTP, viser).
"""
