"""How sketchpilot maps its commands and telemetry onto the Tello SDK.

Command -> ``rc a b c d`` (each -100..100, scaled by `TelloConfig.max_rc_pct`):

====== ============================ ===================== ===========================
rc     Tello meaning (SDK guide)    sketchpilot Command   mapping
====== ============================ ===================== ===========================
a      left/right, right positive   roll, left positive   a = -roll * max_rc_pct
b      forward/back, fwd positive   pitch, fwd positive   b = +pitch * max_rc_pct
c      up/down, up positive         vz, up positive       c = +vz * max_rc_pct
d      yaw, clockwise positive      yaw_rate, ccw pos.    d = -yaw_rate * max_rc_pct
====== ============================ ===================== ===========================

The signs of a and d follow the SDK's own ``right x`` and ``cw x`` commands (the SDK
does not spell out rc's signs). Telemetry goes the other way: the Tello's FRD attitude
and velocities (see `state`) become FLU: roll as is, pitch, yaw and the y and z
velocities negated; altitude is the state's ``h`` (height above the take-off point).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.drone.tello.commands import RC_MAX
from sketchpilot.drone.tello.state import TelloState
from sketchpilot.drone.tello.timing import TelloSessionConfig

# The Tello's camera: 82.6 deg diagonal field of view (DJI spec) on a 4:3 sensor, which
# is 70.2 deg horizontally; 30 frames a second.
TELLO_HFOV_DEG = 70.2
TELLO_FPS = 30.0


@dataclass(frozen=True, slots=True)
class TelloConfig:
    """How sketchpilot flies a Tello.

    max_rc_pct: the stick deflection that Command 1.0 maps to, 1..100 (a speed limit).
    video: send ``streamon`` on connect and decode the stream.
    hfov_deg: the camera's horizontal field of view.

    Raises:
        ValueError: max_rc_pct outside 1..100 or hfov_deg outside (0, 180).
    """

    session: TelloSessionConfig = field(default_factory=TelloSessionConfig)
    max_rc_pct: int = RC_MAX
    video: bool = True
    hfov_deg: float = TELLO_HFOV_DEG

    def __post_init__(self) -> None:
        if isinstance(self.max_rc_pct, bool) or not isinstance(self.max_rc_pct, int):
            raise ValueError(f"max_rc_pct must be an integer, got {self.max_rc_pct!r}")
        if not 1 <= self.max_rc_pct <= RC_MAX:
            raise ValueError(f"max_rc_pct must be in 1..{RC_MAX}, got {self.max_rc_pct}")
        if not (math.isfinite(self.hfov_deg) and 0 < self.hfov_deg < 180):
            raise ValueError(f"hfov_deg must be in (0, 180), got {self.hfov_deg}")


def rc_from_command(command: Command, max_rc_pct: int = RC_MAX) -> tuple[int, int, int, int]:
    """The ``rc a b c d`` values for `command` (module docstring for the signs)."""
    return (
        round(-command.roll * max_rc_pct),
        round(command.pitch * max_rc_pct),
        round(command.vz * max_rc_pct),
        round(-command.yaw_rate * max_rc_pct),
    )


def telemetry_from_state(state: TelloState, phase: DroneState, time_s: float) -> Telemetry:
    """A Telemetry sample (FLU, SI) from one Tello state (FRD)."""
    return Telemetry(
        time_s=time_s,
        state=phase,
        battery_pct=state.battery_pct,
        altitude_m=max(0.0, state.height_m),
        roll_rad=state.roll_rad,
        pitch_rad=-state.pitch_rad,
        yaw_rad=-state.yaw_rad,
        vx_m_s=state.vgx_m_s,
        vy_m_s=-state.vgy_m_s,
        vz_m_s=-state.vgz_m_s,
    )
