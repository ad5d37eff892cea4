"""Observers of a running station: they read its states and commands and never command it.

Shadow twins of the physical agents (twins.py) and the session recording tap (recording_tap.py).
"""
