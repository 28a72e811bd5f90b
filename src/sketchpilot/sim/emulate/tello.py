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

import argparse
import asyncio
import contextlib
import dataclasses
import logging
import math
import signal
import socket
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from sketchpilot.clock import Clock, WallClock
from sketchpilot.command import Command
from sketchpilot.drone.api import Drone, DroneState, Telemetry
from sketchpilot.drone.tello.commands import (
    CONTROL_UDP_PORT,
    RC_MAX,
    SPEED_MAX_CM_S,
    SPEED_MIN_CM_S,
    STATE_UDP_PORT,
    VIDEO_UDP_PORT,
)
from sketchpilot.drone.tello.drone import TELLO_FPS, TELLO_HFOV_DEG
from sketchpilot.drone.tello.state import STANDARD_GRAVITY_M_S2, TelloState, format_state
from sketchpilot.drone.tello.video import (
    FRAME_HEIGHT_PX,
    FRAME_WIDTH_PX,
    NAL_PPS,
    NAL_SPS,
    H264Encoder,
    nal_type,
    nal_units,
    packetize,
)
from sketchpilot.errors import LinkLost, SketchpilotError
from sketchpilot.geometry import wrap_angle_rad
from sketchpilot.sim.config import CameraParams, SimConfig
from sketchpilot.sim.truth import GroundTruth, Pose

logger = logging.getLogger(__name__)

TruthSource = Callable[[], GroundTruth | None]

# SDK 2.0 ranges of the relative moves.
_MOVE_MIN_CM, _MOVE_MAX_CM = 20, 500
_TURN_MIN_DEG, _TURN_MAX_DEG = 1, 360
_MOVES_M = {
    "forward": (1.0, 0.0, 0.0),
    "back": (-1.0, 0.0, 0.0),
    "left": (0.0, 1.0, 0.0),
    "right": (0.0, -1.0, 0.0),
    "up": (0.0, 0.0, 1.0),
    "down": (0.0, 0.0, -1.0),
}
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


def _port(name: str, value: int, *, allow_zero: bool = False) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    if not (0 if allow_zero else 1) <= value <= 65535:
        raise ValueError(f"{name} must be a UDP port number, got {value}")


@dataclass(frozen=True, slots=True)
class TelloEmulatorConfig:
    """Where the emulator listens and sends, and its timing.

    command_port: where it receives commands (0: a free port, see `TelloEmulator.port`).
    state_port, video_port: the client's ports it sends state and video to.
    auto_land_s: it lands after this long without a command (a Tello: 15 s).
    reply_timeout_s: how long ``takeoff``, ``land`` and moves may take before ``error``.
    sdk_version: what ``sdk?`` answers; "13" also sends the SDK 1.3 state string (no
    mission-pad fields).

    Raises:
        ValueError: a port out of range, or a time or rate that is not positive.
    """

    host: str = "127.0.0.1"
    command_port: int = CONTROL_UDP_PORT
    state_port: int = STATE_UDP_PORT
    video_port: int = VIDEO_UDP_PORT
    auto_land_s: float = 15.0
    state_rate_hz: float = 10.0
    control_rate_hz: float = 50.0
    reply_timeout_s: float = 15.0
    video_gop_frames: int = 30
    sdk_version: str = "20"

    def __post_init__(self) -> None:
        _port("command_port", self.command_port, allow_zero=True)
        _port("state_port", self.state_port)
        _port("video_port", self.video_port)
        for name in ("auto_land_s", "state_rate_hz", "control_rate_hz", "reply_timeout_s"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{name} must be a number, got {value!r}")
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive, got {value}")
        if self.video_gop_frames < 1:
            raise ValueError(f"video_gop_frames must be at least 1, got {self.video_gop_frames}")

    @classmethod
    def from_port_base(cls, port_base: int, **kwargs: Any) -> TelloEmulatorConfig:
        """Ports spaced as the SDK's: commands on N, state to N+1, video to N+2222."""
        _port("port base", port_base)
        if port_base + 2222 > 65535:
            raise ValueError(f"port base {port_base} is too high: video would be above 65535")
        return cls(
            command_port=port_base,
            state_port=port_base + 1,
            video_port=port_base + 2222,
            **kwargs,
        )


def split_parameter_sets(access_unit: bytes) -> list[bytes]:
    """Leading SPS and PPS NAL units as pieces of their own, then the rest.

    A Tello sends them in short datagrams (8 and 13 bytes) before each keyframe.
    """
    units = nal_units(access_unit)
    count = 0
    while count < len(units) - 1 and nal_type(units[count]) in (NAL_SPS, NAL_PPS):
        count += 1
    rest = b"".join(units[count:])
    return [*units[:count], rest] if rest else units[:count]


def state_from_telemetry(
    telemetry: Telemetry | None, truth: GroundTruth | None, motor_time_s: float
) -> TelloState:
    """The Tello state (FRD) for a simulator telemetry sample (FLU)."""
    if telemetry is None:
        return TelloState(0.0, 0.0, 0.0, 0.0, 100.0, tof_m=0.1, agz_m_s2=-STANDARD_GRAVITY_M_S2)
    airborne = telemetry.state.airborne or telemetry.state is DroneState.LANDING
    height_m = telemetry.altitude_m if airborne else 0.0
    floor_z_m = truth.pose.z_m if truth is not None else height_m
    # The accelerometer of a drone not accelerating reads the specific force -g, in FRD
    # body axes: g (sin pitch, -sin roll cos pitch, -cos roll cos pitch), pitch nose-up.
    g = STANDARD_GRAVITY_M_S2
    pitch_frd, roll = -telemetry.pitch_rad, telemetry.roll_rad
    return TelloState(
        pitch_rad=pitch_frd,
        roll_rad=roll,
        yaw_rad=wrap_angle_rad(-telemetry.yaw_rad),
        height_m=height_m,
        battery_pct=min(100.0, max(0.0, telemetry.battery_pct)),
        vgx_m_s=telemetry.vx_m_s,
        vgy_m_s=-telemetry.vy_m_s,
        vgz_m_s=-telemetry.vz_m_s,
        templ_c=60.0,
        temph_c=63.0,
        # The downward sensor reads 10 cm at rest on the ground (its minimum).
        tof_m=max(0.1, height_m + 0.1) if airborne else 0.1,
        baro_m=100.0 + floor_z_m,
        motor_time_s=motor_time_s,
        agx_m_s2=g * math.sin(pitch_frd),
        agy_m_s2=-g * math.sin(roll) * math.cos(pitch_frd),
        agz_m_s2=-g * math.cos(roll) * math.cos(pitch_frd),
    )


def _ints(words: list[str], count: int) -> list[int] | None:
    if len(words) != count:
        return None
    try:
        return [int(w) for w in words]
    except ValueError:
        return None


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
        values = _ints(args, 4)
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
            values = _ints(args, 1)
            if values is None or not SPEED_MIN_CM_S <= values[0] <= SPEED_MAX_CM_S:
                return "error"
            self._speed_cm_s = float(values[0])
            return "ok"
        if verb == "port":
            values = _ints(args, 2)
            if values is None or not all(1 <= v <= 65535 for v in values):
                return "error"
            self._state_port, self._video_port = values
            return "ok"
        if verb in ("takeoff", "land", *_MOVES_M, "cw", "ccw"):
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
        values = _ints(args, 1)
        if values is None:
            return "error"
        amount = values[0]
        if verb in ("cw", "ccw"):
            if not _TURN_MIN_DEG <= amount <= _TURN_MAX_DEG:
                return "out of range"
            turn_rad = math.radians(amount) * (-1.0 if verb == "cw" else 1.0)
            offset_m = (0.0, 0.0, 0.0)
        else:
            if not _MOVE_MIN_CM <= amount <= _MOVE_MAX_CM:
                return "out of range"
            turn_rad = 0.0
            offset_m = tuple(axis * amount / 100 for axis in _MOVES_M[verb])  # type: ignore[assignment]
        if self._truth_now() is None:
            return "error Not supported"
        self._action = self._spawn(self._move(offset_m, turn_rad, addr))
        self._action_is_move = True
        return None

    async def _move(
        self, offset_m: tuple[float, float, float], turn_rad: float, addr: tuple[str, int]
    ) -> None:
        """Fly a relative move on the ground truth with a proportional controller."""
        start = self._truth_now()
        assert start is not None
        p0 = start.pose
        cos_y, sin_y = math.cos(p0.yaw_rad), math.sin(p0.yaw_rad)
        dx, dy, dz = offset_m
        goal = Pose(
            p0.x_m + cos_y * dx - sin_y * dy,
            p0.y_m + sin_y * dx + cos_y * dy,
            p0.z_m + dz,
            wrap_angle_rad(p0.yaw_rad + turn_rad),
        )
        # yaw error accumulates so that a 360 degree turn goes all the way round
        turned_rad, last_yaw = 0.0, p0.yaw_rad
        limit = self._speed_cm_s / SPEED_MAX_CM_S
        deadline_s = self._clock.now_s() + self.config.reply_timeout_s
        dt_s = 1.0 / self.config.control_rate_hz
        while self._clock.now_s() < deadline_s:
            truth = self._truth_now()
            if truth is None or not self._phase.airborne:
                self._reply("error", addr)
                return
            pose = truth.pose
            turned_rad += wrap_angle_rad(pose.yaw_rad - last_yaw)
            last_yaw = pose.yaw_rad
            ex, ey, ez = goal.x_m - pose.x_m, goal.y_m - pose.y_m, goal.z_m - pose.z_m
            eyaw = turn_rad - turned_rad
            if math.hypot(ex, ey, ez) < 0.05 and abs(eyaw) < math.radians(3):
                self._rc = Command.hover()
                self._reply("ok", addr)
                return
            c, s = math.cos(pose.yaw_rad), math.sin(pose.yaw_rad)
            forward, left = c * ex + s * ey, -s * ex + c * ey
            self._rc = Command.clamped(
                roll=max(-limit, min(limit, 0.8 * left)),
                pitch=max(-limit, min(limit, 0.8 * forward)),
                vz=max(-1.0, min(1.0, 1.5 * ez)),
                yaw_rate=max(-1.0, min(1.0, 1.5 * eyaw)),
            )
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


# -- command line --------------------------------------------------------------------


def tello_sim_config(render_width_px: int = 480, render_height_px: int = 360) -> SimConfig:
    """A simulator configuration with a Tello-like camera: 4:3, 70 deg horizontally.

    It renders at `render_width_px` x `render_height_px` (cheaper than 960x720); the
    emulator scales the images up for the video stream.
    """
    camera = dataclasses.replace(
        CameraParams.load(),
        width_px=render_width_px,
        height_px=render_height_px,
        hfov_deg=TELLO_HFOV_DEG,
        fps=TELLO_FPS,
    )
    return SimConfig(camera=camera)


def register_emulator(subparsers: argparse._SubParsersAction[Any]) -> None:
    parser = subparsers.add_parser(
        "tello",
        help="a simulated DJI/Ryze Tello on UDP (SDK 2.0 text protocol)",
        description=(
            "Run the simulator behind the Tello SDK: commands on UDP port 8889, the state "
            "string to the client's port 8890, H.264 video to its port 11111 after "
            "`streamon`. Any Tello client on this computer can fly it: point it at the "
            "address below instead of 192.168.10.1. Stop with Ctrl-C."
        ),
    )
    parser.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default 127.0.0.1, this computer only)",
    )
    parser.add_argument(
        "--port-base",
        type=int,
        default=CONTROL_UDP_PORT,
        metavar="N",
        help="listen for commands on port N and send the state to port N+1 and the video "
        "to port N+2222 of the client (default 8889: the Tello's own 8889, 8890, 11111)",
    )
    parser.add_argument(
        "--auto-land",
        type=float,
        default=15.0,
        metavar="SECONDS",
        help="land after this long without a command (default 15, as a Tello)",
    )
    parser.add_argument(
        "--sim-seed", type=int, default=0, metavar="N", help="seed for the simulator's noise"
    )
    parser.set_defaults(func=_run_cli)


def _run_cli(args: argparse.Namespace) -> int:
    from sketchpilot.cli import UsageError

    try:
        config = TelloEmulatorConfig.from_port_base(
            args.port_base, host=args.host, auto_land_s=args.auto_land
        )
    except ValueError as exc:
        raise UsageError(str(exc)) from exc
    if args.sim_seed < 0:
        raise UsageError(f"--sim-seed must not be negative, got {args.sim_seed}")
    return asyncio.run(_serve(config, args.sim_seed))


async def _serve(config: TelloEmulatorConfig, seed: int) -> int:
    from sketchpilot.drone.sim import SimDrone

    clock = WallClock()
    sim = SimDrone(dataclasses.replace(tello_sim_config(), seed=seed), clock=clock, paced=True)
    emulator = TelloEmulator(sim, clock=clock, config=config, truth=lambda: sim.last_truth)
    await emulator.start()
    print(
        f"Tello emulator listening on {config.host}:{emulator.port}; state goes to the "
        f"client's port {config.state_port}, video to its port {config.video_port}. "
        "Ctrl-C stops it.",
        flush=True,
    )
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    # A polite kill (SIGTERM) stops it as Ctrl-C does: the simulator process is closed.
    with contextlib.suppress(NotImplementedError, RuntimeError):
        loop.add_signal_handler(signal.SIGTERM, stop.set)
    try:
        await stop.wait()
    finally:
        await emulator.close()
    return 0
