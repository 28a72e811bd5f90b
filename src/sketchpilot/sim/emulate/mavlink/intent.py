"""The emulated vehicle's configuration, its counters, and what it asks of the
simulator (`Intent`)."""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

from sketchpilot.checks import check_positive
from sketchpilot.drone.mavlink import wire
from sketchpilot.drone.mavlink.mapping import BodyVelocity
from sketchpilot.drone.mavlink.wire import Flavour


class Action(enum.Enum):
    """A one-off request to the simulator."""

    TAKEOFF = "takeoff"
    LAND = "land"
    KILL = "kill"


@dataclass(frozen=True, slots=True)
class Intent:
    """What the simulator should do now: `actions` once, then fly `velocity` (body
    FRD, m/s and rad/s clockwise), or hold position when it is None."""

    actions: tuple[Action, ...] = ()
    velocity: BodyVelocity | None = None


@dataclass(frozen=True, slots=True)
class VehicleConfig:
    """The emulated autopilot. video_port: where the camera says its RTP stream goes.
    telemetry_rate_hz: ATTITUDE and position messages per second. arm_denied_reason:
    refuse every arming with this STATUSTEXT (a failing pre-flight check)."""

    flavour: Flavour = Flavour.PX4
    system_id: int = wire.VEHICLE_SYSTEM_ID
    video_port: int = 5600
    telemetry_rate_hz: float = 20.0
    takeoff_altitude_m: float = 1.5
    arm_denied_reason: str | None = None
    camera_size_px: tuple[int, int] = (640, 360)
    camera_fps: float = 30.0
    camera_hfov_deg: float = 80.0

    def __post_init__(self) -> None:
        if not 1 <= self.system_id <= 254:
            raise ValueError(f"system_id must be in 1..254, got {self.system_id}")
        if not 1 <= self.video_port <= 65535:
            raise ValueError(f"video_port must be in 1..65535, got {self.video_port}")
        check_positive("telemetry_rate_hz", self.telemetry_rate_hz, "Hz")
        check_positive("takeoff_altitude_m", self.takeoff_altitude_m, "metres")


@dataclass(slots=True)
class Counters:
    """What the vehicle could not or would not use."""

    malformed_frames: int = 0
    foreign_messages: int = 0
    unsupported_commands: int = 0
    setpoints: int = 0
    by_type: dict[str, int] = field(default_factory=dict)
