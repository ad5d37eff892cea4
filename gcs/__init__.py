"""Mixed-reality ground control station for quadrotor swarms.

World frame ENU (x east, y north, z up) in metres, body frame FLU, quaternions
scalar-first (w, x, y, z) body->world. Arrays of agent quantities are shaped
(N, ...) with the agent index first.
"""

__version__ = "0.1.0"
