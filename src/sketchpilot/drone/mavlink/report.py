"""What a vehicle last said about itself, and that as sketchpilot's `Telemetry`.

MAVLink reports NED velocities, FRD attitude (pitch nose up, heading clockwise from
north), altitude in millimetres and battery in percent, spread over several
messages; `VehicleReport.update(msg)` keeps the newest of each and `telemetry()`
converts them once, into SI units and REP-103's frames.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.drone.mavlink import wire
from sketchpilot.drone.mavlink.mapping import ned_to_body_flu, yaw_from_heading

_HOVER_SPEED_M_S = 0.1  # slower than this in the air is hovering


def _finite(*values: float) -> tuple[float, ...]:
    return tuple(float(x) if math.isfinite(x) else 0.0 for x in values)


@dataclass(slots=True)
class VehicleReport:
    """The newest values heard (SI units, NED); `statustext`: recent (time, text) lines."""

    armed: bool = False
    custom_mode: int = 0
    landed_state: int = wire.LANDED_UNDEFINED
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    heading_rad: float = 0.0
    vn_m_s: float = 0.0
    ve_m_s: float = 0.0
    vd_m_s: float = 0.0
    altitude_m: float = 0.0
    battery_pct: float = 100.0
    statustext: deque[tuple[float, str]] = field(default_factory=lambda: deque(maxlen=8))

    def update(self, msg: Any) -> bool:
        """Take in a telemetry message; True when it is one that telemetry is published on
        (ATTITUDE, the fastest stream)."""
        kind = msg.get_type()
        if kind == "ATTITUDE":
            self.roll_rad, self.pitch_rad, self.heading_rad = _finite(msg.roll, msg.pitch, msg.yaw)
            return True
        if kind == "LOCAL_POSITION_NED":
            self.vn_m_s, self.ve_m_s, self.vd_m_s = _finite(msg.vx, msg.vy, msg.vz)
        elif kind == "GLOBAL_POSITION_INT":
            self.altitude_m = msg.relative_alt / 1000.0
        elif kind in ("SYS_STATUS", "BATTERY_STATUS") and msg.battery_remaining >= 0:
            self.battery_pct = float(msg.battery_remaining)  # -1: not known
        elif kind == "EXTENDED_SYS_STATE" and msg.landed_state != wire.LANDED_UNDEFINED:
            self.landed_state = int(msg.landed_state)  # UNDEFINED keeps the last one
        return False

    def telemetry(self, now_s: float, *, killed: bool = False) -> Telemetry:
        """As sketchpilot's Telemetry: FLU body velocity, REP-103 attitude."""
        forward, left, up = ned_to_body_flu(self.vn_m_s, self.ve_m_s, self.vd_m_s, self.heading_rad)
        return Telemetry(
            time_s=now_s,
            state=self.drone_state(math.hypot(forward, left, up), killed),
            battery_pct=min(100.0, max(0.0, self.battery_pct)),
            altitude_m=max(0.0, self.altitude_m),
            roll_rad=self.roll_rad,
            pitch_rad=-self.pitch_rad,  # MAVLink: nose up positive; sketchpilot: nose down
            yaw_rad=yaw_from_heading(self.heading_rad),
            vx_m_s=forward,
            vy_m_s=left,
            vz_m_s=up,
        )

    def drone_state(self, speed_m_s: float, killed: bool) -> DroneState:
        if killed:
            return DroneState.EMERGENCY
        landed = self.landed_state
        if landed == wire.LANDED_TAKEOFF:
            return DroneState.TAKING_OFF
        if landed == wire.LANDED_LANDING:
            return DroneState.LANDING
        if landed == wire.LANDED_IN_AIR:
            return DroneState.FLYING if speed_m_s > _HOVER_SPEED_M_S else DroneState.HOVERING
        return DroneState.LANDED
