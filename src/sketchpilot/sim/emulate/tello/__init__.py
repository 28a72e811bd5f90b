"""`sketchpilot emulate tello`: the simulator behind the Tello SDK's text protocol.

Written to the SDK (Tello SDK 2.0 user guide), not to sketchpilot's driver, so that any
Tello client software can fly it:

- UDP commands on `command_port` (8889); each is answered to its sender as a Tello
  does: ``ok``, ``error`` (for example ``takeoff`` while flying, ``land`` on the
  ground), a value for the read commands, ``unknown command: X`` otherwise. ``rc`` gets
  no reply (clients never wait for one). ``takeoff`` and ``land`` answer once done.
- After ``command``, the state string at about 10 Hz to the client's address, port
  `state_port` (8890), in the SDK 2.0 format.
- After ``streamon``, the simulated camera as raw H.264 (960x720, re-scaled from the
  renderer when its size differs) in 1460-byte datagrams to the client's port
  `video_port` (11111); SPS and PPS go in datagrams of their own before each keyframe,
  as a Tello sends them.
- The drone lands by itself after `auto_land_s` (15 s) without any command.
- ``port s v`` (SDK 2.0) moves the state and video ports. Relative moves (``forward
  50``, ``cw 90``...) are flown on the simulator's ground truth; ``flip``, ``go``,
  ``curve`` and the mission-pad commands answer ``error Not supported``.
- After ``emergency`` (or a crash) ``takeoff`` works again, from the simulator's start
  pad (it resets the simulated drone first).

Axes: the simulator is FLU (REP-103); the state string is in the Tello's FRD axes
(`sketchpilot.drone.tello.state`), so pitch, yaw and the y and z velocities change sign.
"""

from __future__ import annotations

from sketchpilot.sim.emulate.tello.cli import register_emulator, tello_sim_config
from sketchpilot.sim.emulate.tello.config import TelloEmulatorConfig
from sketchpilot.sim.emulate.tello.emulator import TelloEmulator, VideoTiming
from sketchpilot.sim.emulate.tello.wire import split_parameter_sets, state_from_telemetry

__all__ = [
    "TelloEmulator",
    "TelloEmulatorConfig",
    "VideoTiming",
    "register_emulator",
    "split_parameter_sets",
    "state_from_telemetry",
    "tello_sim_config",
]
