"""`MavlinkDrone`: the `Drone` interface over MAVLink, for PX4 and ArduPilot Copter.

The session (`session.py`) keeps the rules; this module owns the sockets and the
clock, and turns the `Drone` verbs into each autopilot's sequence:

- PX4: setpoints stream from the take-off on; arm, NAV_TAKEOFF (up to its
  MIS_TAKEOFF_ALT, then Hold), OFFBOARD once it holds in the air: the velocities fly it.
- ArduPilot Copter: GUIDED, arm, NAV_TAKEOFF to `takeoff_altitude_m`; body-frame
  velocities are flown in GUIDED.

land() is NAV_LAND, emergency() is the kill command (disarm in flight), each awaiting
its COMMAND_ACK: a refusal raises `CommandRejected` with the vehicle's own words
(its STATUSTEXT). Video comes from the stream the camera advertises.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
from collections import OrderedDict
from collections.abc import AsyncIterator
from dataclasses import dataclass, field

from sketchpilot.checks import check_positive
from sketchpilot.clock import Clock, sleep_until_or_set
from sketchpilot.command import Command
from sketchpilot.drone.api import CameraInfo, Frame, Telemetry
from sketchpilot.drone.ardrone.video import CaptureClock
from sketchpilot.drone.mavlink import wire
from sketchpilot.drone.mavlink.events import (
    CommandAnswered,
    Event,
    LinkDown,
    StatusText,
    TelemetryUpdated,
    VehicleFound,
    VideoAdvertised,
)
from sketchpilot.drone.mavlink.link import (
    DatagramEndpoint,
    LinkUrl,
    local_address_for,
    parse_url,
)
from sketchpilot.drone.mavlink.mapping import VelocityLimits, command_to_body_velocity
from sketchpilot.drone.mavlink.session import MavlinkSession, SessionConfig
from sketchpilot.drone.mavlink.video import RtpVideoDecoder, RtpVideoReceiver
from sketchpilot.drone.mavlink.wire import Flavour
from sketchpilot.errors import CommandRejected, CommandTimeout, LinkLost
from sketchpilot.latest import Latest

_log = logging.getLogger(__name__)

DEFAULT_URL = "udpin://0.0.0.0:14540"
_STAMP_HISTORY = 256
NAN = math.nan


@dataclass(frozen=True, slots=True)
class MavlinkConfig:
    """How to reach and fly a MAVLink vehicle.

    url: `udpin://HOST:PORT` (listen there; PX4's offboard link sends to 14540) or
    `udpout://HOST:PORT` (send there first). limits: what a full command asks for.
    takeoff_altitude_m: ArduPilot's take-off height (PX4 uses its MIS_TAKEOFF_ALT).
    connect_timeout_s: how long connect() waits for the vehicle's HEARTBEAT.
    offboard_timeout_s: how long after a take-off PX4 may take to hold in the air.
    camera: the image size and field of view the video is expected to have.
    """

    url: str = DEFAULT_URL
    limits: VelocityLimits = field(default_factory=VelocityLimits)
    session: SessionConfig = field(default_factory=SessionConfig)
    takeoff_altitude_m: float = 1.5
    connect_timeout_s: float = 10.0
    offboard_timeout_s: float = 30.0
    camera: CameraInfo = field(default_factory=lambda: CameraInfo(640, 360, 80.0, 30.0))

    def __post_init__(self) -> None:
        parse_url(self.url)  # validates
        check_positive("takeoff_altitude_m", self.takeoff_altitude_m, "metres")
        check_positive("connect_timeout_s", self.connect_timeout_s, "seconds")
        check_positive("offboard_timeout_s", self.offboard_timeout_s, "seconds")


class MavlinkDrone:
    """A PX4 or ArduPilot vehicle as a `Drone` (see the module docstring). `session`:
    the protocol state and its counters; `decoder`: the video's; `flavour` once connected.
    """

    def __init__(self, config: MavlinkConfig | None = None, *, clock: Clock) -> None:
        self.config = config if config is not None else MavlinkConfig()
        self._clock = clock
        self._url: LinkUrl = parse_url(self.config.url)
        self.session = MavlinkSession(clock.now_s(), self.config.session)
        self.decoder = RtpVideoDecoder()
        self._capture_clock = CaptureClock()
        self._endpoint: DatagramEndpoint | None = None
        self._video: RtpVideoReceiver | None = None
        self._task: asyncio.Task[None] | None = None
        self._offboard_task: asyncio.Task[None] | None = None
        self._video_task: asyncio.Task[None] | None = None
        self._wake: asyncio.Event | None = None
        self._found: asyncio.Future[None] | None = None
        self._answers: dict[int, asyncio.Future[CommandAnswered]] = {}
        self._frames: Latest[Frame] = Latest()
        self._telemetry: Latest[Telemetry] = Latest()
        self._frame_id = 0
        # frame_id -> the picture's RTP timestamp (90 kHz), for latency figures.
        self._rtp_stamps: OrderedDict[int, int] = OrderedDict()
        self._was_armed = False
        self._lost: LinkLost | None = None
        self._closed = False
        self.status_texts: list[str] = []

    @property
    def camera(self) -> CameraInfo:
        return self.config.camera

    @property
    def last_telemetry(self) -> Telemetry | None:
        return self._telemetry.value

    @property
    def flavour(self) -> Flavour | None:
        return self.session.flavour

    # ---- lifecycle -----------------------------------------------------------------

    async def connect(self) -> None:
        """Open the link and wait for the vehicle's HEARTBEAT.

        Raises:
            LinkLost: the socket cannot be opened, or no autopilot was heard within
                `connect_timeout_s`.
            CommandRejected: called after close().
        """
        if self._closed:
            raise CommandRejected("this MAVLink connection was closed: open a new one")
        if self._task is not None:
            return
        loop = asyncio.get_running_loop()
        self._found = loop.create_future()
        self._wake = asyncio.Event()
        self._endpoint = await DatagramEndpoint.open(self._url, self._on_datagram)
        self._task = loop.create_task(self._run())
        try:
            await asyncio.wait_for(asyncio.shield(self._found), self.config.connect_timeout_s)
        except TimeoutError:
            await self.close()
            raise LinkLost(
                f"no PX4 or ArduPilot vehicle was heard on {self.config.url} within "
                f"{self.config.connect_timeout_s:g} s: is it sending to this computer?"
            ) from None
        except BaseException:
            await self.close()
            raise

    async def close(self) -> None:
        """Stop the link and the video (safe to call twice)."""
        if self._closed:
            return
        self._closed = True
        for task in (self._offboard_task, self._video_task, self._task):
            if task is not None and task is not asyncio.current_task():
                task.cancel()
                with contextlib.suppress(asyncio.CancelledError):
                    await task
        if self._video is not None:
            self._video.close()
        if self._endpoint is not None:
            self._endpoint.close()
        for answer in self._answers.values():
            if not answer.done():
                answer.cancel()
        self._frames.close(self._lost)
        self._telemetry.close(self._lost)

    # ---- Drone requests ------------------------------------------------------------

    def _live(self) -> MavlinkSession:
        if self._lost is not None:
            raise self._lost
        if self._closed:
            raise CommandRejected("the MAVLink connection is closed")
        if self._task is None or self.session.flavour is None:
            raise CommandRejected("the MAVLink vehicle is not connected: call connect() first")
        return self.session

    async def _command(self, command: int, *params: float, component: int = 1) -> None:
        session = self._live()
        now_s = self._clock.now_s()
        previous = self._answers.pop(command, None)
        if previous is not None and not previous.done():
            previous.cancel()
        answer: asyncio.Future[CommandAnswered] = asyncio.get_running_loop().create_future()
        self._answers[command] = answer
        self._send(session.command_long(command, params, now_s, component=component))
        result = await answer
        if result.result is None:
            name = wire.COMMAND_NAMES.get(command, str(command))
            timeout = self.config.session.ack_timeout_s * (self.config.session.retries + 1)
            raise CommandTimeout(name, timeout)
        if not result.accepted:
            raise CommandRejected(result.describe())

    async def _set_mode(self, custom_mode: int) -> None:
        flavour = self._live().flavour
        base = wire.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        if flavour is Flavour.PX4:
            main, sub = wire.px4_mode_of(custom_mode)
            await self._command(wire.CMD_DO_SET_MODE, base, main, sub)
        else:
            await self._command(wire.CMD_DO_SET_MODE, base, custom_mode)

    async def arm(self) -> None:
        """Arm the motors. Raises CommandRejected with the vehicle's reason if denied."""
        await self._command(wire.CMD_COMPONENT_ARM_DISARM, 1.0)

    async def takeoff(self) -> None:
        session = self._live()
        session.killed = False
        if session.flavour is Flavour.ARDUPILOT:
            await self._set_mode(wire.CopterMode.GUIDED)
            await self.arm()
            session.streaming = True
            await self._command(
                wire.CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, self.config.takeoff_altitude_m
            )
            return
        # PX4: the setpoint stream must exist before OFFBOARD is asked for.
        session.streaming = True
        await self.arm()
        await self._command(wire.CMD_NAV_TAKEOFF, NAN, NAN, NAN, NAN, NAN, NAN, NAN)
        if self._offboard_task is not None:
            self._offboard_task.cancel()
        self._offboard_task = asyncio.get_running_loop().create_task(self._offboard_when_held())

    async def _offboard_when_held(self) -> None:
        """PX4: OFFBOARD whenever the vehicle holds in the air, until it is down again:
        once the take-off ends in Hold, and again after PX4 fell back to Hold because
        setpoints stopped for a moment (COM_OF_LOSS_T), so that the page flies again."""
        session = self.session
        deadline = self._clock.now_s() + self.config.offboard_timeout_s
        seen_flying = False
        while seen_flying or self._clock.now_s() < deadline:
            flying = session.armed or session.landed_state != wire.LANDED_ON_GROUND
            if seen_flying and not flying:
                return  # landed, disarmed or killed
            seen_flying = seen_flying or flying
            held = (
                session.landed_state == wire.LANDED_IN_AIR and session.custom_mode == wire.PX4_HOLD
            )
            if session.armed and held:
                try:
                    await self._set_mode(wire.PX4_OFFBOARD)
                except LinkLost:
                    return
                except (CommandRejected, CommandTimeout) as exc:
                    _log.warning("PX4 stays in Hold: %s", exc)
                    await self._clock.sleep(1.0)  # ask again, but not in a burst
            await self._clock.sleep(0.1)
        _log.warning("PX4 did not hold in the air within %g s", self.config.offboard_timeout_s)

    def _stop_mode_changes(self) -> None:
        if self._offboard_task is not None:
            self._offboard_task.cancel()
        self.session.cancel(wire.CMD_DO_SET_MODE)

    async def land(self) -> None:
        self._stop_mode_changes()
        await self._command(wire.CMD_NAV_LAND, 0, 0, 0, NAN, NAN, NAN, NAN)

    async def emergency(self) -> None:
        """Motors off now (MAV_CMD_COMPONENT_ARM_DISARM with the kill code)."""
        session = self._live()
        self._stop_mode_changes()
        session.streaming = False
        session.killed = True
        await self._command(wire.CMD_COMPONENT_ARM_DISARM, 0.0, wire.KILL_MAGIC)

    async def reset(self) -> None:
        """Leave the emergency state once the vehicle is disarmed on the ground."""
        session = self._live()
        if session.armed and session.landed_state != wire.LANDED_ON_GROUND:
            raise CommandRejected("the vehicle is still armed in the air: land it first")
        session.killed = False

    def send(self, command: Command) -> None:
        if not isinstance(command, Command):
            raise ValueError(f"send() takes a Command, got {type(command).__name__}")
        session = self._live()
        velocity = command_to_body_velocity(command, self.config.limits)
        if session.set_velocity(velocity, self._clock.now_s()) and self._wake is not None:
            self._wake.set()  # a new setpoint goes out now, not at the next 20 Hz tick

    def frames(self) -> AsyncIterator[Frame]:
        """Decoded camera frames; Frame.time_s is the capture time estimated from the
        RTP timestamps (the camera's own clock) as the AR.Drone driver does its own."""
        return aiter(self._frames)

    def rtp_timestamp_of(self, frame_id: int) -> int | None:
        """The RTP timestamp (90 kHz) a recent frame (the last 256) was sent with."""
        return self._rtp_stamps.get(frame_id)

    def telemetry(self) -> AsyncIterator[Telemetry]:
        return aiter(self._telemetry)

    # ---- the link ------------------------------------------------------------------

    def _send(self, datagram: bytes) -> None:
        if self._endpoint is not None:
            self._endpoint.send(datagram)

    def _on_datagram(self, data: bytes, addr: tuple[str, int]) -> None:
        if self._closed:
            return
        known = self.session.system_id
        events = self.session.receive(data, self._clock.now_s())
        if known is None and self.session.system_id is not None and self._endpoint is not None:
            self._endpoint.remote = addr  # udpin: answer where the vehicle sends from
        for event in events:
            self._handle(event)

    def _handle(self, event: Event) -> None:
        match event:
            case TelemetryUpdated(telemetry=telemetry):
                armed = self.session.armed
                if self._was_armed and not armed:
                    self.session.streaming = False  # landed and disarmed (or killed)
                self._was_armed = armed
                self._telemetry.publish(telemetry)
            case VehicleFound(system_id=system, flavour=flavour):
                _log.info("MAVLink vehicle %d (%s) on %s", system, flavour.value, self.config.url)
                if self._found is not None and not self._found.done():
                    self._found.set_result(None)
                if self._wake is not None:
                    self._wake.set()
            case CommandAnswered(command=command):
                answer = self._answers.pop(command, None)
                if answer is not None and not answer.done():
                    answer.set_result(event)
            case StatusText(text=text):
                _log.info("vehicle says: %s", text)
                self.status_texts = [*self.status_texts[-19:], text]
            case VideoAdvertised(port=port):
                if self._video is None and self._video_task is None:
                    self._video_task = asyncio.get_running_loop().create_task(
                        self._open_video(port)
                    )
            case LinkDown(silent_s=silent):
                error = LinkLost(
                    f"the MAVLink vehicle on {self.config.url} stopped sending heartbeats "
                    f"({silent:.1f} s)"
                )
                self._lost = error
                for answer in self._answers.values():
                    if not answer.done():
                        answer.set_exception(error)
                self._frames.close(error)
                self._telemetry.close(error)

    async def _open_video(self, port: int) -> None:
        if self._video is not None or self._closed:
            return
        host = self._url.host if self._url.listen else local_address_for(self._url.host)
        try:
            self._video = await RtpVideoReceiver.open(host, port, self._on_video_packet)
        except LinkLost as exc:
            _log.warning("no video: %s", exc)
            return
        _log.info("video: RTP/H.264 on UDP %s:%d", host, port)

    def _on_video_packet(self, packet: bytes) -> None:
        if self._lost is not None or self._closed:
            return
        now_s = self._clock.now_s()
        for image, timestamp in self.decoder.feed(packet):
            self._frame_id += 1
            self._rtp_stamps[self._frame_id] = timestamp
            while len(self._rtp_stamps) > _STAMP_HISTORY:
                self._rtp_stamps.popitem(last=False)
            time_s = self._capture_clock.capture_time_s(timestamp // 90, now_s)  # 90 kHz
            self._frames.publish(Frame(self._frame_id, time_s, image))

    async def _run(self) -> None:
        session = self.session
        assert self._wake is not None
        while not self._closed:
            out, events = session.poll(self._clock.now_s())
            for datagram in out:
                self._send(datagram)
            for event in events:
                self._handle(event)
            if self._lost is not None:
                return
            self._wake.clear()
            await sleep_until_or_set(self._clock, session.next_deadline_s(), self._wake)
