"""Headless runs on the simulated clock: the closed loop (loop.py) and planner scenarios (scenario*.py)."""
