"""Robust deep-RL decision making for automated driving (highway tactics on SUMO, parking on pymunk)."""

__version__ = "0.1.0"
