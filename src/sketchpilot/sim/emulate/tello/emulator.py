"""`TelloEmulator`: a simulated drone behind the Tello SDK on UDP (see the package).

The protocol is `TelloPeer`'s (`peer.py`, sans-I/O): this host owns the sockets, feeds
the peer each datagram with the simulator's phase, telemetry and ground truth, sends
its replies, and flies what it asks for (take-off, landing, relative moves, the motors
cut, the video on or off), answering the long ones through `TelloPeer.finished`.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import socket
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from sketchpilot.clock import Clock
from sketchpilot.drone.api import Drone, DroneState
from sketchpilot.drone.tello.video import (
    FRAME_HEIGHT_PX,
    FRAME_WIDTH_PX,
    H264Encoder,
    packetize,
)
from sketchpilot.errors import LinkLost, SketchpilotError
from sketchpilot.sim.emulate.tello.config import TelloEmulatorConfig
from sketchpilot.sim.emulate.tello.moves import (
    RelativeMove,
)
from sketchpilot.sim.emulate.tello.peer import Ask, TelloPeer
from sketchpilot.sim.emulate.tello.wire import (
    split_parameter_sets,
)
from sketchpilot.sim.truth import GroundTruth

logger = logging.getLogger(__name__)

TruthSource = Callable[[], GroundTruth | None]

_TIMING_HISTORY = 1024


@dataclass(frozen=True, slots=True)
class VideoTiming:
    """One frame through the emulator: the simulator's capture time, when the emulator
    got it, and when its last datagram was sent (all on the emulator's clock)."""

    frame_id: int
    capture_s: float
    received_s: float
    sent_s: float


class _CommandProtocol(asyncio.DatagramProtocol):
    def __init__(self, emulator: TelloEmulator) -> None:
        self._emulator = emulator

    def datagram_received(self, data: bytes, addr: tuple[str | int, ...]) -> None:
        self._emulator._on_datagram(data, (str(addr[0]), int(addr[1])))

    def error_received(self, exc: Exception) -> None:
        logger.debug("command socket: %s", exc)


class TelloEmulator:
    """A simulated drone behind the Tello SDK (module docstring). One client at a time:
    the last one to send a command gets the state and video."""

    def __init__(
        self,
        drone: Drone,
        *,
        clock: Clock,
        config: TelloEmulatorConfig | None = None,
        truth: TruthSource | None = None,
    ) -> None:
        self.drone = drone
        self.config = config if config is not None else TelloEmulatorConfig()
        self._clock = clock
        self._truth = truth
        self._transport: asyncio.DatagramTransport | None = None
        self._tasks: list[asyncio.Task[None]] = []
        self._video_task: asyncio.Task[None] | None = None
        self._action: asyncio.Task[None] | None = None
        self._client: tuple[str, int] | None = None
        self.peer = TelloPeer(self.config, clock.now_s())
        self.video_datagrams_sent = 0
        self.video_timings: deque[VideoTiming] = deque(maxlen=_TIMING_HISTORY)
        """The newest frames sent, in order (for benchmarks and diagnostics)."""

    @property
    def auto_landings(self) -> int:
        """How many times it landed by itself for lack of commands."""
        return self.peer.auto_landings

    @property
    def port(self) -> int:
        """The command port it listens on (the real one when 0 was asked for)."""
        if self._transport is None:
            raise SketchpilotError("the Tello emulator is not started")
        return int(self._transport.get_extra_info("sockname")[1])

    async def start(self) -> None:
        """Connect the simulator and listen for commands.

        Raises:
            LinkLost: the simulator does not start, or the port is taken.
        """
        loop = asyncio.get_running_loop()
        try:
            self._transport, _ = await loop.create_datagram_endpoint(
                lambda: _CommandProtocol(self),
                local_addr=(self.config.host, self.config.command_port),
                family=socket.AF_INET,
            )
        except OSError as exc:
            raise LinkLost(
                f"cannot listen on {self.config.host}:{self.config.command_port}: "
                f"{exc.strerror or exc}"
            ) from exc
        try:
            await self.drone.connect()
        except BaseException:
            self._transport.close()
            self._transport = None
            await self.drone.close()
            raise
        self._last_command_s = self._clock.now_s()
        self._tasks = [
            asyncio.create_task(self._run_state(), name="tello-emulator-state"),
            asyncio.create_task(self._run_control(), name="tello-emulator-control"),
        ]

    async def close(self) -> None:
        tasks = [*self._tasks, self._video_task, self._action]
        for task in tasks:
            if task is not None:
                task.cancel()
        for task in tasks:
            if task is not None:
                with contextlib.suppress(asyncio.CancelledError, SketchpilotError):
                    await task
        self._tasks = []
        if self._transport is not None:
            self._transport.close()
            self._transport = None
        await self.drone.close()

    # -- commands: the peer decides, this host flies ------------------------------

    def _reply(self, text: str, addr: tuple[str, int]) -> None:
        if self._transport is not None:
            self._transport.sendto(text.encode("ascii"), addr)

    def _on_datagram(self, data: bytes, addr: tuple[str, int]) -> None:
        now_s = self._clock.now_s()
        telemetry = self.drone.last_telemetry
        out = self.peer.on_datagram(data, self._phase, telemetry, self._truth_now(), now_s)
        if not out.heard:
            logger.debug("ignoring a datagram with no command: %r", data[:32])
            return
        self._client = addr
        if out.reply is not None:
            self._reply(out.reply, addr)
        for ask in out.asks:
            self._do(ask, out.move, addr)

    def _do(self, ask: Ask, move: RelativeMove | None, addr: tuple[str, int]) -> None:
        if ask is Ask.CANCEL:
            self._cancel_action()
        elif ask is Ask.EMERGENCY:
            self._spawn(self._call(self.drone.emergency()))
        elif ask is Ask.AUTO_LAND:
            logger.info("no command for %.0f s: landing", self.config.auto_land_s)
            self._cancel_action()
            self._spawn(self._call(self.drone.land()))
        elif ask in (Ask.VIDEO_ON, Ask.VIDEO_OFF):
            self._set_video(ask is Ask.VIDEO_ON)
        elif ask is Ask.MOVE:
            assert move is not None
            self._action = self._spawn(self._move(move, addr))
        elif ask is Ask.LAND:
            self._action = self._spawn(self._land(addr))
        else:
            reset = ask is Ask.RESET_AND_TAKEOFF
            self._action = self._spawn(self._takeoff(addr, reset=reset))

    @property
    def _phase(self) -> DroneState:
        telemetry = self.drone.last_telemetry
        return DroneState.LANDED if telemetry is None else telemetry.state

    def _truth_now(self) -> GroundTruth | None:
        return self._truth() if self._truth is not None else None

    def _spawn(self, coro: Any) -> asyncio.Task[None]:
        task: asyncio.Task[None] = asyncio.create_task(coro)
        task.add_done_callback(self._log_failure)
        return task

    @staticmethod
    def _log_failure(task: asyncio.Task[None]) -> None:
        if not task.cancelled() and task.exception() is not None:
            logger.warning("Tello emulator task failed: %s", task.exception())

    async def _call(self, coro: Any) -> None:
        try:
            await coro
        except SketchpilotError as exc:
            logger.info("the simulator refused: %s", exc)

    def _cancel_action(self) -> None:
        if self._action is not None and not self._action.done():
            self._action.cancel()
        self._action = None

    def _finish(self, ok: bool, addr: tuple[str, int]) -> None:
        self._reply(self.peer.finished(ok, self._clock.now_s()), addr)

    async def _wait_phase(self, done: Callable[[DroneState], bool]) -> bool:
        deadline_s = self._clock.now_s() + self.config.reply_timeout_s
        while self._clock.now_s() < deadline_s:
            if done(self._phase):
                return True
            await self._clock.sleep(1.0 / self.config.control_rate_hz)
        return False

    async def _takeoff(self, addr: tuple[str, int], *, reset: bool) -> None:
        try:
            if reset:
                await self.drone.reset()
            await self.drone.takeoff()
        except SketchpilotError as exc:
            logger.info("take-off refused by the simulator: %s", exc)
            self._finish(False, addr)
            return
        up = await self._wait_phase(lambda p: p in (DroneState.HOVERING, DroneState.FLYING))
        self._finish(up, addr)

    async def _land(self, addr: tuple[str, int]) -> None:
        try:
            await self.drone.land()
        except SketchpilotError as exc:
            logger.info("landing refused by the simulator: %s", exc)
            self._finish(False, addr)
            return
        down = await self._wait_phase(lambda p: not p.airborne and p is not DroneState.LANDING)
        self._finish(down, addr)

    async def _move(self, move: RelativeMove, addr: tuple[str, int]) -> None:
        """Fly a relative move on the ground truth; answer once there."""
        deadline_s = self._clock.now_s() + self.config.reply_timeout_s
        dt_s = 1.0 / self.config.control_rate_hz
        while self._clock.now_s() < deadline_s:
            truth = self._truth_now()
            if truth is None or not self._phase.airborne:
                break
            command = move.update(truth.pose)
            if command is None:
                self._finish(True, addr)
                return
            self.peer.rc = command
            await self._clock.sleep(dt_s)
        self._finish(False, addr)

    # -- streams -------------------------------------------------------------------

    def _set_video(self, on: bool) -> None:
        if on and (self._video_task is None or self._video_task.done()):
            self._video_task = self._spawn(self._run_video())
        elif not on and self._video_task is not None:
            self._video_task.cancel()
            self._video_task = None

    async def _run_state(self) -> None:
        period_s = 1.0 / self.config.state_rate_hz
        next_s = self._clock.now_s()
        while True:
            next_s += period_s
            await self._clock.sleep_until(next_s)
            for ask in self.peer.tick(self._phase, self._clock.now_s()).asks:
                self._do(ask, None, self._client or ("127.0.0.1", 0))
            if self.peer.sdk_mode and self._client is not None and self._transport is not None:
                state = self.peer.state_datagram(self.drone.last_telemetry, self._truth_now())
                self._transport.sendto(state, (self._client[0], self.peer.state_port))

    async def _run_control(self) -> None:
        # The simulator expires a command that is not refreshed; an rc holds until the
        # next one, so the setpoint is resent at the control rate while flying.
        period_s = 1.0 / self.config.control_rate_hz
        while True:
            await self._clock.sleep(period_s)
            if self._phase in (DroneState.FLYING, DroneState.HOVERING):
                with contextlib.suppress(SketchpilotError):
                    self.drone.send(self.peer.rc)

    async def _run_video(self) -> None:
        encoder = H264Encoder(gop_frames=self.config.video_gop_frames)
        async for frame in self.drone.frames():
            if self._client is None or self._transport is None:
                continue
            received_s = self._clock.now_s()
            image = self._resize(frame.image)
            target = (self._client[0], self.peer.video_port)
            for piece in split_parameter_sets(encoder.encode(image)):
                for datagram in packetize(piece):
                    self._transport.sendto(datagram, target)
                    self.video_datagrams_sent += 1
            self.video_timings.append(
                VideoTiming(frame.frame_id, frame.time_s, received_s, self._clock.now_s())
            )

    @staticmethod
    def _resize(image: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
        if image.shape[:2] == (FRAME_HEIGHT_PX, FRAME_WIDTH_PX):
            return image
        resized = cv2.resize(
            image, (FRAME_WIDTH_PX, FRAME_HEIGHT_PX), interpolation=cv2.INTER_LINEAR
        )
        return np.ascontiguousarray(resized, dtype=np.uint8)
