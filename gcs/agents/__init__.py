"""Agents: the registry, the flight state machine and the one backend interface every kind of agent has."""
