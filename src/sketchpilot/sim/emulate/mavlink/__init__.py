"""`sketchpilot emulate px4|ardupilot`: the simulator behind MAVLink, as PX4 or
ArduPilot Copter presents itself to ground stations and SDKs.

`vehicle.py` (the autopilot's rules, sans-I/O), `streams.py` (its messages),
`params.py` (its few parameters), `emulator.py` (sockets, simulator, video) and
`cli.py` (the command line).
"""

from sketchpilot.sim.emulate.mavlink.cli import register_emulator
from sketchpilot.sim.emulate.mavlink.emulator import EmulatorConfig, MavlinkEmulator
from sketchpilot.sim.emulate.mavlink.intent import VehicleConfig
from sketchpilot.sim.emulate.mavlink.vehicle import MavlinkVehicle

__all__ = [
    "EmulatorConfig",
    "MavlinkEmulator",
    "MavlinkVehicle",
    "VehicleConfig",
    "register_emulator",
]
