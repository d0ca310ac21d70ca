"""Mapless Lab: a browser-based experiment lab for mapless robot navigation with deep RL."""

__version__ = "0.1.0"
