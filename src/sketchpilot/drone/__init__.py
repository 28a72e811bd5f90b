"""Drones: one async interface for the simulator and the real drivers."""
