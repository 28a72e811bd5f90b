"""A small, honest `Drone` for tests of the web interface and the control loop.

`FakeDrone` keeps the state machine of a real drone (take off from landed only, land,
emergency, reset after a crash), records every command it is sent, and, on `step(dt_s)`,
integrates the newest command into a pose (1 m/s at full pitch or roll, 1 m/s climb,
90 deg/s turn) and publishes telemetry, a camera frame and ground truth.
"""

from __future__ import annotations

import math
from collections.abc import AsyncIterator

import numpy as np

from sketchpilot.clock import Clock
from sketchpilot.command import Command
from sketchpilot.control.arbiter import Arbiter
from sketchpilot.control.loop import Assist, AssistExtras
from sketchpilot.control.station import Station
from sketchpilot.drone.api import CameraInfo, DroneState, Frame, Telemetry
from sketchpilot.errors import CommandRejected
from sketchpilot.events import EventBus
from sketchpilot.geometry import Pose
from sketchpilot.latest import Latest
from sketchpilot.sim.truth import GroundTruth


class FakeDrone:
    def __init__(self, clock: Clock, camera: CameraInfo | None = None) -> None:
        self._clock = clock
        self._camera = camera or CameraInfo(width_px=320, height_px=180, hfov_deg=78.0, fps=30.0)
        self.state = DroneState.LANDED
        self.command = Command.hover()
        self.commands_sent = 0
        self.calls: list[str] = []
        self.pose = Pose(0.0, 0.0, 0.0, 0.0)
        self.battery_pct = 90.0
        self._frame_id = 0
        self._frames: Latest[Frame] = Latest()
        self._telemetry: Latest[Telemetry] = Latest()
        self.last_truth: GroundTruth | None = None

    @property
    def camera(self) -> CameraInfo:
        return self._camera

    @property
    def last_telemetry(self) -> Telemetry | None:
        return self._telemetry.value

    async def connect(self) -> None:
        self.calls.append("connect")
        self.publish()

    async def close(self) -> None:
        self.calls.append("close")
        self._frames.close()
        self._telemetry.close()

    async def takeoff(self) -> None:
        self.calls.append("takeoff")
        if self.state is not DroneState.LANDED:
            raise CommandRejected(f"cannot take off while {self.state.value}")
        self.state = DroneState.FLYING
        self.pose = Pose(self.pose.x_m, self.pose.y_m, 1.0, self.pose.yaw_rad)
        self.publish()

    async def land(self) -> None:
        self.calls.append("land")
        if self.state.airborne:
            self.state = DroneState.LANDED
            self.pose = Pose(self.pose.x_m, self.pose.y_m, 0.0, self.pose.yaw_rad)
        self.publish()

    async def emergency(self) -> None:
        self.calls.append("emergency")
        self.state = DroneState.EMERGENCY
        self.publish()

    async def reset(self) -> None:
        self.calls.append("reset")
        if self.state not in (DroneState.CRASHED, DroneState.EMERGENCY):
            raise CommandRejected("nothing to reset: the drone has not crashed")
        self.state = DroneState.LANDED
        self.pose = Pose(0.0, 0.0, 0.0, 0.0)
        self.publish()

    def send(self, command: Command) -> None:
        self.command = command
        self.commands_sent += 1

    def step(self, dt_s: float) -> None:
        """Fly the newest command for dt_s and publish telemetry, a frame and truth."""
        if self.state.airborne:
            c, p = self.command, self.pose
            yaw = p.yaw_rad + math.radians(90.0) * c.yaw_rate * dt_s
            # Body FLU velocity (pitch forward, roll left) rotated into the world frame.
            vx = c.pitch * math.cos(yaw) - c.roll * math.sin(yaw)
            vy = c.pitch * math.sin(yaw) + c.roll * math.cos(yaw)
            z = max(0.0, p.z_m + c.vz * dt_s)
            self.pose = Pose(p.x_m + vx * dt_s, p.y_m + vy * dt_s, z, yaw)
        self.publish()

    def publish(self) -> None:
        now_s = self._clock.now_s()
        self._telemetry.publish(
            Telemetry(
                time_s=now_s,
                state=self.state,
                battery_pct=self.battery_pct,
                altitude_m=self.pose.z_m,
                yaw_rad=self.pose.yaw_rad,
            )
        )
        self._frame_id += 1
        image = np.zeros((self._camera.height_px, self._camera.width_px, 3), np.uint8)
        image[:, :, 1] = self._frame_id % 256
        self.last_truth = GroundTruth(self._frame_id, now_s, self.pose, ())
        self._frames.publish(Frame(self._frame_id, now_s, image, self.last_truth))

    def frames(self) -> AsyncIterator[Frame]:
        return self._frames.__aiter__()

    def telemetry(self) -> AsyncIterator[Telemetry]:
        return self._telemetry.__aiter__()


def bare_station(
    drone: FakeDrone,
    clock: Clock,
    *,
    assist: Assist | None = None,
    extras: AssistExtras | None = None,
    bus: EventBus | None = None,
) -> Station:
    """A station over `drone` with no flight of its own (the given fakes, if any)."""
    return Station(drone, clock, Arbiter(), bus or EventBus(), assist=assist, extras=extras)
