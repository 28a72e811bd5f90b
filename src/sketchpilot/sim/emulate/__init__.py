"""Emulators: the simulator behind a real drone's wire protocol, on loopback."""
