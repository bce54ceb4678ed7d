"""Simulated JHU ROV: the decoupled per-DOF plant (3) of Smallwood and Whitcomb, and its node."""
