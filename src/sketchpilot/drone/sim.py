"""`SimDrone`: the `Drone` interface over the built-in simulator's child process.

Two ways to run it:

- `paced=True`: the simulator runs in real time by itself and streams frames at the
  camera rate (for people watching: `make run`, the web page, `sketchpilot sim demo`).
- `paced=False` (stepped): simulated time moves only when `await drone.advance_to(t_s)`
  is called; it steps physics to t_s, renders every frame whose capture time falls in
  that span, and returns once the new frames and telemetry are published. Plug it into
  a `SimClock` so a whole asyncio program runs on simulated time, faster than real
  time::

      clock = SimClock()
      drone = SimDrone(clock=clock, paced=False)
      clock.set_advance(drone.advance_to)
      await drone.connect()
      ticker = asyncio.create_task(clock.run())

Frame and telemetry times are on the given clock: the clock's time at `connect()` is the
simulator's time 0.

Ground truth is for evaluation: each frame carries its own (`Frame.truth`, which real
drivers leave None); `last_truth` (the newest frame's) and `world` are the simulated
drone's own, outside the `Drone` interface.

The simulator process is started through multiprocessing (a fork server, or 'spawn'),
which imports the main script again in the child: a script that builds a SimDrone must
keep its work under `if __name__ == "__main__":`.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import AsyncIterator

import numpy as np
import numpy.typing as npt

from sketchpilot.clock import Clock
from sketchpilot.command import Command
from sketchpilot.drone.api import CameraInfo, Frame, Telemetry
from sketchpilot.errors import CommandRejected, LinkLost
from sketchpilot.geometry import Pose
from sketchpilot.latest import Latest
from sketchpilot.sim.config import SimConfig
from sketchpilot.sim.process import SimProcess
from sketchpilot.sim.truth import GroundTruth
from sketchpilot.sim.world import World

log = logging.getLogger(__name__)


class SimDrone:
    """The simulated AR.Drone-like quadcopter (see the module docstring).

    Raises (from its methods): `LinkLost` once the simulator process is gone,
    `CommandRejected` for requests the drone cannot do now (a take-off while crashed) and
    for calls before `connect()`.
    """

    def __init__(self, config: SimConfig | None = None, *, clock: Clock, paced: bool) -> None:
        self.config = config if config is not None else SimConfig()
        if not isinstance(self.config, SimConfig):
            raise ValueError(f"config must be a SimConfig, got {type(config).__name__}")
        self._clock = clock
        self._paced = bool(paced)
        self._frames: Latest[Frame] = Latest()
        self._telemetry: Latest[Telemetry] = Latest()
        self._last_truth: GroundTruth | None = None
        self._offset_s = 0.0
        self._sim_time_s = 0.0
        self._process: SimProcess | None = None
        self._closed = False

    # ------------------------------------------------------------------ properties

    @property
    def camera(self) -> CameraInfo:
        return self.config.camera_info

    @property
    def world(self) -> World:
        """The world the drone flies in: room, start pad and named objects."""
        return self.config.world

    @property
    def paced(self) -> bool:
        return self._paced

    @property
    def last_telemetry(self) -> Telemetry | None:
        return self._telemetry.value

    @property
    def last_frame(self) -> Frame | None:
        return self._frames.value

    @property
    def last_truth(self) -> GroundTruth | None:
        """Ground truth of the newest frame (same frame_id), or None before the first."""
        return self._last_truth

    @property
    def child_pid(self) -> int | None:
        """The simulator process's id while it runs (for diagnostics and tests)."""
        return None if self._process is None else self._process.pid

    # ------------------------------------------------------------------ lifecycle

    async def connect(self) -> None:
        """Start the simulator process; the drone is then landed on its start pad.

        Raises:
            LinkLost: the simulator could not start (for example no OpenGL for
                offscreen rendering) or did not answer in time.
        """
        if self._closed:
            raise CommandRejected("this SimDrone was closed: make a new one")
        if self._process is not None:
            return
        process = SimProcess(
            self.config,
            paced=self._paced,
            on_frame=self._on_frame,
            on_telemetry=self._on_telemetry,
            on_lost=self._on_lost,
        )
        self._process = process
        await process.start()
        self._offset_s = self._clock.now_s()
        if not self._paced:
            # Time 0: publish the first telemetry and frame before anyone asks.
            await process.advance(0.0)

    async def close(self) -> None:
        """Stop the simulator process (safe to call twice); iterators then end."""
        if self._closed:
            return
        self._closed = True
        if self._process is not None:
            await self._process.close()
        self._frames.close()
        self._telemetry.close()

    def _on_lost(self, error: LinkLost) -> None:
        log.warning("simulator lost: %s", error)
        self._frames.close(error)
        self._telemetry.close(error)

    def _on_frame(
        self, frame_id: int, time_s: float, image: npt.NDArray[np.uint8], truth: GroundTruth
    ) -> None:
        t = self._offset_s + time_s
        truth = dataclasses.replace(truth, time_s=t)
        self._last_truth = truth
        self._frames.publish(Frame(frame_id, t, image, truth))

    def _on_telemetry(self, telemetry: Telemetry) -> None:
        self._sim_time_s = telemetry.time_s
        self._telemetry.publish(
            dataclasses.replace(telemetry, time_s=self._offset_s + telemetry.time_s)
        )

    def _live(self) -> SimProcess:
        if self._process is None or self._closed:
            raise CommandRejected("the simulated drone is not connected: call connect() first")
        if self._process.lost is not None:
            raise LinkLost(str(self._process.lost))
        return self._process

    # ------------------------------------------------------------------ Drone

    async def takeoff(self) -> None:
        await self._live().request("takeoff")

    async def land(self) -> None:
        await self._live().request("land")

    async def emergency(self) -> None:
        await self._live().request("emergency")

    async def reset(self, pose: Pose | None = None) -> None:
        """Leave crashed/emergency: landed on the start pad, or at `pose` (hovering there
        when it is more than 0.2 m above the floor).

        Raises:
            ValueError: the pose is not finite, outside the room or inside furniture.
        """
        if pose is not None:
            self.config.world.check_pose(pose)
        await self._live().request("reset", pose)

    def send(self, command: Command) -> None:
        """Fly `command` until the next one; it expires after the airframe's
        command_timeout_s and the drone hovers.

        Raises:
            ValueError: not a Command. LinkLost: the simulator is gone.
        """
        if not isinstance(command, Command):
            raise ValueError(f"send() takes a Command, got {type(command).__name__}")
        self._live().send_command(command)

    def frames(self) -> AsyncIterator[Frame]:
        return aiter(self._frames)

    def telemetry(self) -> AsyncIterator[Telemetry]:
        return aiter(self._telemetry)

    # ------------------------------------------------------------------ stepped time

    async def advance_to(self, t_s: float) -> None:
        """Stepped mode: step the simulator to time `t_s` on the clock.

        Returns once the frames and telemetry due by then are published. A time at or
        before the simulator's present does nothing.

        Raises:
            CommandRejected: the drone is paced (it keeps its own time).
            ValueError: `t_s` is not finite.
            LinkLost: the simulator is gone.
        """
        if self._paced:
            raise CommandRejected("advance_to is for stepped simulators (paced=False)")
        process = self._live()
        sim_t = float(t_s) - self._offset_s
        if not sim_t == sim_t or sim_t in (float("inf"), float("-inf")):
            raise ValueError(f"advance_to needs a finite time, got {t_s!r}")
        await process.advance(sim_t)
