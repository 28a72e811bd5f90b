"""The `Drone` interface every drone implements, and the types it exchanges.

Simulated and real drones look the same to the rest of sketchpilot: the control loop
calls `send(Command)` at 100 Hz, reads `frames()` and `telemetry()`, and never knows
which drone it flies. Units are SI; angles in radians; body velocities in the FLU frame
(see `sketchpilot.geometry`).
"""

from __future__ import annotations

import enum
import math
from collections.abc import AsyncIterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from sketchpilot.command import Command

if TYPE_CHECKING:  # only the simulator fills it (and it pulls in no MuJoCo)
    from sketchpilot.sim.truth import GroundTruth


class DroneState(enum.Enum):
    """What the drone is doing, as its pilot would say it."""

    LANDED = "landed"
    TAKING_OFF = "taking_off"
    FLYING = "flying"
    HOVERING = "hovering"
    LANDING = "landing"
    CRASHED = "crashed"
    EMERGENCY = "emergency"

    @property
    def airborne(self) -> bool:
        return self in (DroneState.TAKING_OFF, DroneState.FLYING, DroneState.HOVERING)


@dataclass(frozen=True, slots=True)
class Telemetry:
    """One telemetry sample.

    time_s: capture time on the drone's clock (the injected Clock for the simulator).
    battery_pct: 0-100. altitude_m: height above the ground under the drone.
    roll/pitch/yaw_rad: attitude, REP-103 (roll right-wing-down positive, pitch
    nose-down positive, yaw counter-clockwise positive). vx/vy/vz_m_s: body-frame
    FLU velocity.
    """

    time_s: float
    state: DroneState
    battery_pct: float
    altitude_m: float
    roll_rad: float = 0.0
    pitch_rad: float = 0.0
    yaw_rad: float = 0.0
    vx_m_s: float = 0.0
    vy_m_s: float = 0.0
    vz_m_s: float = 0.0

    def __post_init__(self) -> None:
        for name in (
            "time_s",
            "battery_pct",
            "altitude_m",
            "roll_rad",
            "pitch_rad",
            "yaw_rad",
            "vx_m_s",
            "vy_m_s",
            "vz_m_s",
        ):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"Telemetry.{name} must be finite, got {getattr(self, name)!r}")


@dataclass(frozen=True, slots=True, eq=False)
class Frame:
    """One camera frame.

    frame_id: increases by one per frame from the drone's camera (gaps mean drops).
    time_s: capture time, on the same clock as Telemetry.time_s.
    image: (height, width, 3) uint8 BGR, C-contiguous. Treat it as read-only.
    truth: the simulator's ground truth of this very frame, for evaluation only (the
    dataset's true boxes, the studies' scoring, benchmarks, tests); every real driver
    leaves it None, and nothing that flies may read it.
    """

    frame_id: int
    time_s: float
    image: npt.NDArray[np.uint8]
    truth: GroundTruth | None = None

    def __post_init__(self) -> None:
        img = self.image
        if img.dtype != np.uint8 or img.ndim != 3 or img.shape[2] != 3:
            raise ValueError(
                f"Frame.image must be (H, W, 3) uint8 BGR, got {img.shape} {img.dtype}"
            )

    @property
    def width_px(self) -> int:
        return int(self.image.shape[1])

    @property
    def height_px(self) -> int:
        return int(self.image.shape[0])


@dataclass(frozen=True, slots=True)
class CameraInfo:
    """The front camera: image size in pixels, horizontal field of view, frame rate.

    mount_m: the camera's optical centre relative to the drone's centre, body FLU frame,
    in metres, where it is known ((0, 0, 0): taken to be at the centre). Reconstruction
    uses it to turn the drone's positions into the camera's.
    """

    width_px: int
    height_px: int
    hfov_deg: float
    fps: float
    mount_m: tuple[float, float, float] = (0.0, 0.0, 0.0)

    @property
    def vfov_deg(self) -> float:
        half = math.radians(self.hfov_deg) / 2
        return math.degrees(2 * math.atan(math.tan(half) * self.height_px / self.width_px))

    @property
    def focal_px(self) -> float:
        """Pinhole focal length in pixels."""
        return self.width_px / 2 / math.tan(math.radians(self.hfov_deg) / 2)


@runtime_checkable
class Drone(Protocol):
    """The async interface of every drone, simulated or real.

    - `connect()` opens the link and leaves the drone landed and ready; `close()`
      releases it (landing first is the caller's business) and is safe to call twice.
    - `takeoff()`, `land()`, `emergency()` (motors off now) and `reset()` (leave the
      crashed or emergency state) are requests: they return once sent, and the
      telemetry shows their effect. They raise `CommandRejected` when the drone cannot
      do it now, `LinkLost` when the link is gone.
    - `send(command)` sets the command to fly; it never blocks. The driver resends the
      latest command at the drone's own rate and hovers when none came for its
      command timeout.
    - `frames()` yields the latest frame each time one is newer than the last yielded
      (a slow consumer skips frames; it never builds a queue). `telemetry()` does the
      same for telemetry. Both end with `LinkLost` when the link dies.
    - `last_telemetry` is the newest sample, or None before the first.
    """

    @property
    def camera(self) -> CameraInfo: ...

    @property
    def last_telemetry(self) -> Telemetry | None: ...

    async def connect(self) -> None: ...

    async def close(self) -> None: ...

    async def takeoff(self) -> None: ...

    async def land(self) -> None: ...

    async def emergency(self) -> None: ...

    async def reset(self) -> None: ...

    def send(self, command: Command) -> None: ...

    def frames(self) -> AsyncIterator[Frame]: ...

    def telemetry(self) -> AsyncIterator[Telemetry]: ...


class DroneWrapper:
    """A `Drone` that passes everything to `inner`: subclass it to watch or add to a
    drone's traffic (logging, timing) by overriding only the methods concerned."""

    def __init__(self, inner: Drone) -> None:
        self.inner = inner

    @property
    def camera(self) -> CameraInfo:
        return self.inner.camera

    @property
    def last_telemetry(self) -> Telemetry | None:
        return self.inner.last_telemetry

    async def connect(self) -> None:
        await self.inner.connect()

    async def close(self) -> None:
        await self.inner.close()

    async def takeoff(self) -> None:
        await self.inner.takeoff()

    async def land(self) -> None:
        await self.inner.land()

    async def emergency(self) -> None:
        await self.inner.emergency()

    async def reset(self) -> None:
        await self.inner.reset()

    def send(self, command: Command) -> None:
        self.inner.send(command)

    def frames(self) -> AsyncIterator[Frame]:
        return self.inner.frames()

    def telemetry(self) -> AsyncIterator[Telemetry]:
        return self.inner.telemetry()


def link_lost_of(drone: object) -> BaseException | None:
    """Why `drone`'s link is down now, for a driver that reconnects by itself (it has a
    `link_lost` property, and keeps `frames()` and `telemetry()` open meanwhile); None
    while the link is up or when the drone does not say. Looks through `DroneWrapper`s."""
    while isinstance(drone, DroneWrapper):
        drone = drone.inner
    lost = getattr(drone, "link_lost", None)
    return lost if isinstance(lost, BaseException) else None
