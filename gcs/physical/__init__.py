"""Physical agents: PX4 vehicles over MAVLink posed by motion capture, behind the one agent interface.

`PhysicalBackend` (backend.py) joins a `MavlinkBackend` and a mocap source into one
`AgentBackend`; `build_physical` / `PhysicalAgents` (agents.py) construct and start them from
`PhysicalSettings` (settings.py); `EmulatedRig` (emulated_rig.py) runs the emulated PX4
vehicles and mocap system of the demo in a child process.
"""
