"""`TelloEmulator`: a simulated drone behind the Tello SDK on UDP (see the package)."""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import socket
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from sketchpilot.clock import Clock
from sketchpilot.command import Command
from sketchpilot.drone.api import Drone, DroneState
from sketchpilot.drone.tello.commands import RC_MAX, SPEED_MAX_CM_S, SPEED_MIN_CM_S
from sketchpilot.drone.tello.state import STANDARD_GRAVITY_M_S2, format_state
from sketchpilot.drone.tello.video import (
    FRAME_HEIGHT_PX,
    FRAME_WIDTH_PX,
    H264Encoder,
    packetize,
)
from sketchpilot.errors import LinkLost, SketchpilotError
from sketchpilot.sim.emulate.tello.config import TelloEmulatorConfig
from sketchpilot.sim.emulate.tello.moves import (
    MOVE_DIRECTIONS,
    TURNS,
    RelativeMove,
    parse_move,
)
from sketchpilot.sim.emulate.tello.wire import (
    parse_ints,
    split_parameter_sets,
    state_from_telemetry,
)
from sketchpilot.sim.truth import GroundTruth

logger = logging.getLogger(__name__)

TruthSource = Callable[[], GroundTruth | None]

_UNSUPPORTED = frozenset(
    {"flip", "go", "curve", "jump", "mon", "moff", "mdirection", "wifi", "ap", "setfps",
     "setbitrate", "setresolution", "downvision", "motoron", "motoroff", "throwfly",
     "reboot", "EXT"}
)  # fmt: skip
# Commands that take no arguments (emergency is obeyed whatever follows it).
_NO_ARGUMENTS = frozenset({"takeoff", "land", "stop", "streamon", "streamoff"})
# A Tello's serial number is 14 characters; this one says it is not real.
_SERIAL = "0TQEMULATOR000"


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
        self._action_is_move = False
        self._client: tuple[str, int] | None = None
        self._state_port = self.config.state_port
        self._video_port = self.config.video_port
        self._sdk_mode = False
        self._rc = Command.hover()
        self._speed_cm_s = 100.0
        self._last_command_s = clock.now_s()
        self._motor_time_s = 0.0
        self.auto_landings = 0
        """How many times it landed by itself for lack of commands."""
        self.video_datagrams_sent = 0
        self.video_timings: deque[VideoTiming] = deque(maxlen=_TIMING_HISTORY)
        """The newest frames sent, in order (for benchmarks and diagnostics)."""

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

    # -- commands ---------------------------------------------------------------

    def _reply(self, text: str, addr: tuple[str, int]) -> None:
        # The auto-land clock counts from the end of the last command, so a long take-off
        # or move does not count as silence.
        self._last_command_s = self._clock.now_s()
        if self._transport is not None:
            self._transport.sendto(text.encode("ascii"), addr)

    def _on_datagram(self, data: bytes, addr: tuple[str, int]) -> None:
        try:
            text = data.decode("ascii").strip("\r\n\x00 ")
        except UnicodeDecodeError:
            logger.debug("ignoring a command that is not ASCII: %r", data[:32])
            return
        words = text.split()
        if not words:
            return
        self._last_command_s = self._clock.now_s()
        self._client = addr
        verb, args = words[0], words[1:]
        if verb == "command":
            self._sdk_mode = True
            self._reply("ok", addr)
            return
        if not self._sdk_mode:
            self._reply("error", addr)
            return
        if verb == "rc":
            self._on_rc(args)
            return
        reply = self._on_command(verb, args, addr)
        if reply is not None:
            self._reply(reply, addr)

    def _on_rc(self, args: list[str]) -> None:
        values = parse_ints(args, 4)
        if values is None or not all(-RC_MAX <= v <= RC_MAX for v in values):
            logger.debug("ignoring a bad rc: %s", args)
            return
        a, b, c, d = (v / RC_MAX for v in values)
        # rc: a right, b forward, c up, d clockwise positive; Command is FLU.
        self._rc = Command(roll=-a, pitch=b, vz=c, yaw_rate=-d)

    @property
    def _phase(self) -> DroneState:
        telemetry = self.drone.last_telemetry
        return DroneState.LANDED if telemetry is None else telemetry.state

    def _on_command(self, verb: str, args: list[str], addr: tuple[str, int]) -> str | None:
        """The immediate reply, or None when a task will answer later."""
        phase = self._phase
        if verb == "emergency":
            self._cancel_action()
            self._rc = Command.hover()
            self._spawn(self._call(self.drone.emergency()))
            return "ok"
        if args and verb in _NO_ARGUMENTS:
            return "error"
        if verb == "stop":
            # Hover now: a relative move ends here (a take-off or landing goes on).
            if self._moving:
                self._cancel_action()
            self._rc = Command.hover()
            return "ok"
        if verb.endswith("?"):
            return "error" if args else self._read(verb)
        if verb in ("streamon", "streamoff"):
            self._set_video(verb == "streamon")
            return "ok"
        if verb == "speed":
            values = parse_ints(args, 1)
            if values is None or not SPEED_MIN_CM_S <= values[0] <= SPEED_MAX_CM_S:
                return "error"
            self._speed_cm_s = float(values[0])
            return "ok"
        if verb == "port":
            values = parse_ints(args, 2)
            if values is None or not all(1 <= v <= 65535 for v in values):
                return "error"
            self._state_port, self._video_port = values
            return "ok"
        if verb in ("takeoff", "land", *MOVE_DIRECTIONS, *TURNS):
            if self._action is not None and not self._action.done():
                return "error"
            if verb == "takeoff":
                if phase.airborne or phase is DroneState.LANDING:
                    return "error"
                self._action = self._spawn(self._takeoff(addr, phase))
                self._action_is_move = False
                return None
            if not phase.airborne:
                return "error"
            if verb == "land":
                self._action = self._spawn(self._land(addr))
                self._action_is_move = False
                return None
            return self._start_move(verb, args, addr)
        if verb in _UNSUPPORTED:
            return "error Not supported"
        return f"unknown command: {verb}"

    def _read(self, verb: str) -> str:
        telemetry = self.drone.last_telemetry
        state = state_from_telemetry(telemetry, self._truth_now(), self._motor_time_s)
        values = {
            "battery?": f"{round(state.battery_pct)}",
            "speed?": f"{self._speed_cm_s:.1f}",
            "time?": f"{round(self._motor_time_s)}s",
            "height?": f"{round(state.height_m * 10)}dm",
            "temp?": f"{round(state.templ_c)}~{round(state.temph_c)}C",
            "attitude?": (
                f"pitch:{round(math.degrees(state.pitch_rad))};"
                f"roll:{round(math.degrees(state.roll_rad))};"
                f"yaw:{round(math.degrees(state.yaw_rad))};"
            ),
            "baro?": f"{state.baro_m:.6f}",
            "acceleration?": (
                f"agx:{state.agx_m_s2 * 1000 / STANDARD_GRAVITY_M_S2:.2f};"
                f"agy:{state.agy_m_s2 * 1000 / STANDARD_GRAVITY_M_S2:.2f};"
                f"agz:{state.agz_m_s2 * 1000 / STANDARD_GRAVITY_M_S2:.2f};"
            ),
            "tof?": f"{round(state.tof_m * 1000)}mm",
            "wifi?": "90",
            "sdk?": self.config.sdk_version,
            "sn?": _SERIAL,
            "active?": "ok",
        }
        return values.get(verb, f"unknown command: {verb}")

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
        self._action_is_move = False

    @property
    def _moving(self) -> bool:
        """A relative move (not a take-off or landing) is being flown."""
        return self._action_is_move and self._action is not None and not self._action.done()

    async def _wait_phase(self, done: Callable[[DroneState], bool]) -> bool:
        deadline_s = self._clock.now_s() + self.config.reply_timeout_s
        while self._clock.now_s() < deadline_s:
            if done(self._phase):
                return True
            await self._clock.sleep(1.0 / self.config.control_rate_hz)
        return False

    async def _takeoff(self, addr: tuple[str, int], phase: DroneState) -> None:
        self._rc = Command.hover()
        try:
            if phase is not DroneState.LANDED:
                # After an emergency stop or a crash a Tello may take off again; the
                # simulator's reset puts the drone back on its start pad first.
                await self.drone.reset()
            await self.drone.takeoff()
        except SketchpilotError as exc:
            logger.info("take-off refused by the simulator: %s", exc)
            self._reply("error", addr)
            return
        up = await self._wait_phase(lambda p: p in (DroneState.HOVERING, DroneState.FLYING))
        self._reply("ok" if up else "error", addr)

    async def _land(self, addr: tuple[str, int]) -> None:
        self._rc = Command.hover()
        try:
            await self.drone.land()
        except SketchpilotError as exc:
            logger.info("landing refused by the simulator: %s", exc)
            self._reply("error", addr)
            return
        down = await self._wait_phase(lambda p: not p.airborne and p is not DroneState.LANDING)
        self._reply("ok" if down else "error", addr)

    def _start_move(self, verb: str, args: list[str], addr: tuple[str, int]) -> str | None:
        request = parse_move(verb, args)
        if isinstance(request, str):
            return request
        truth = self._truth_now()
        if truth is None:
            return "error Not supported"
        move = RelativeMove(truth.pose, request, self._speed_cm_s / SPEED_MAX_CM_S)
        self._action = self._spawn(self._move(move, addr))
        self._action_is_move = True
        return None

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
                self._rc = Command.hover()
                self._reply("ok", addr)
                return
            self._rc = command
            await self._clock.sleep(dt_s)
        self._rc = Command.hover()
        self._reply("error", addr)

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
        last_s = next_s
        while True:
            next_s += period_s
            await self._clock.sleep_until(next_s)
            now_s = self._clock.now_s()
            phase = self._phase
            if phase.airborne:
                self._motor_time_s += now_s - last_s
            last_s = now_s
            busy = self._action is not None and not self._action.done()
            silent_s = now_s - self._last_command_s
            if phase.airborne and not busy and silent_s >= self.config.auto_land_s:
                # Tello SDK 3.0, "Safety Function": no command for 15 s, it lands.
                logger.info("no command for %.0f s: landing", self.config.auto_land_s)
                self.auto_landings += 1
                self._cancel_action()
                self._rc = Command.hover()
                self._last_command_s = now_s
                self._spawn(self._call(self.drone.land()))
            if self._sdk_mode and self._client is not None and self._transport is not None:
                state = state_from_telemetry(
                    self.drone.last_telemetry, self._truth_now(), self._motor_time_s
                )
                target = (self._client[0], self._state_port)
                sdk2 = self.config.sdk_version != "13"
                self._transport.sendto(format_state(state, mission_pad_fields=sdk2), target)

    async def _run_control(self) -> None:
        # The simulator expires a command that is not refreshed; an rc holds until the
        # next one, so the setpoint is resent at the control rate while flying.
        period_s = 1.0 / self.config.control_rate_hz
        while True:
            await self._clock.sleep(period_s)
            if self._phase in (DroneState.FLYING, DroneState.HOVERING):
                with contextlib.suppress(SketchpilotError):
                    self.drone.send(self._rc)

    async def _run_video(self) -> None:
        encoder = H264Encoder(gop_frames=self.config.video_gop_frames)
        async for frame in self.drone.frames():
            if self._client is None or self._transport is None:
                continue
            received_s = self._clock.now_s()
            image = self._resize(frame.image)
            target = (self._client[0], self._video_port)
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
