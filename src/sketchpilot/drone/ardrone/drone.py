"""`ArdroneDrone`: a Parrot AR.Drone 2.0 behind sketchpilot's `Drone` interface.

It pumps bytes between the sockets and the sans-I/O `ArdroneSession`, decodes the video
with PyAV, and publishes `Telemetry` and `Frame`s. Signs follow `signs.py`:

- `send(Command(roll, pitch, vz, yaw_rate))` flies PCMD(roll=-roll, pitch=-pitch,
  gaz=vz, yaw=-yaw_rate), each a fraction of the maxima in `ArdroneConfig`
  (tilt `euler_angle_max_rad`, `vz_max_m_s`, `yaw_rate_max_rad_s`); the zero command
  is PCMD's hover. A command not refreshed for `command_timeout_s` becomes hover.
- Telemetry: roll = phi, pitch = -theta, yaw = -psi, vx = vx, vy = -vy, vz = -vz
  (sketchpilot's body frame is x forward, y left, z up; the drone's is y right,
  z down).

Link loss: no navdata for `link_timeout_s` makes every request raise `LinkLost`
(`link_lost` says why); the drone hovers and then lands by its own watchdog. With
`reconnect` (the default) the driver then starts a new session by itself, waking the
drone until it answers: it takes the drone as it finds it (flying: held in the air,
hovering, until told to land; landed: left on the ground), flies no command from
before the loss, lands it at once if land() or emergency() was asked meanwhile, and
`frames()` and `telemetry()` simply resume (they end only at `close()`, or at a loss
when `reconnect` is off).

Times are on the given clock. `Telemetry.time_s` is the navdata's arrival time (demo
navdata carries no timestamp). `Frame.time_s` is the capture time estimated from the
PaVE timestamp (`video.CaptureClock`): the drone's clock is not synchronised with ours,
so it is the arrival time less the frame's delay beyond the quickest delivery seen.
`Frame.frame_id` is the PaVE frame number.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import AsyncIterator

from sketchpilot.clock import Clock
from sketchpilot.command import Command
from sketchpilot.drone.api import CameraInfo, Frame, Telemetry
from sketchpilot.drone.ardrone.config import DEFAULT_HOST, ArdroneConfig, ArdronePorts
from sketchpilot.drone.ardrone.pave import PaveFrame
from sketchpilot.drone.ardrone.session import (
    ArdroneSession,
    BadNavdata,
    ConfigFailed,
    Connected,
    LinkDown,
    NavdataReceived,
    StateChanged,
)
from sketchpilot.drone.ardrone.signs import telemetry_from_demo
from sketchpilot.drone.ardrone.transport import DatagramLink, VideoStream
from sketchpilot.drone.ardrone.video import CaptureClock, H264Decoder
from sketchpilot.errors import CommandRejected, LinkLost
from sketchpilot.latest import Latest

_log = logging.getLogger(__name__)

# The AR.Drone 2.0 front camera as streamed in 360p: 92 degrees diagonal, about 80
# horizontally at 16:9 (Parrot's specification), 30 fps.
ARDRONE_CAMERA = CameraInfo(width_px=640, height_px=360, hfov_deg=80.0, fps=30.0)


class ArdroneDrone:
    """The `Drone` interface over the AR.Drone 2.0 protocol (see the module docstring)."""

    def __init__(
        self,
        host: str = DEFAULT_HOST,
        *,
        clock: Clock,
        ports: ArdronePorts | None = None,
        config: ArdroneConfig | None = None,
        reconnect: bool = True,
    ) -> None:
        if not isinstance(host, str) or not host:
            raise ValueError(f"host must be a host name or address, got {host!r}")
        self.host = host
        self.ports = ports if ports is not None else ArdronePorts()
        self.config = config if config is not None else ArdroneConfig()
        self._clock = clock
        self._session: ArdroneSession | None = None
        self._at: DatagramLink | None = None
        self._navdata: DatagramLink | None = None
        self._video: VideoStream | None = None
        self._decoder = H264Decoder()
        self._capture_clock = CaptureClock()
        self._loop_task: asyncio.Task[None] | None = None
        self._connected: asyncio.Future[None] | None = None
        self._frames: Latest[Frame] = Latest()
        self._telemetry: Latest[Telemetry] = Latest()
        self._lost: LinkLost | None = None
        self._closed = False
        self.reconnect = reconnect
        self._after_loss: str | None = None  # "land" or "emergency", asked while lost
        self.links_lost = 0  # how often the link was lost after connecting
        self.lost_s: float | None = None  # when it was last lost, on the clock
        self.restored_s: float | None = None  # when it last came back
        self.at_sent_s: float | None = None  # when the latest AT datagram went out

    # ---- Drone properties ---------------------------------------------------------

    @property
    def camera(self) -> CameraInfo:
        return ARDRONE_CAMERA

    @property
    def last_telemetry(self) -> Telemetry | None:
        return self._telemetry.value

    @property
    def link_lost(self) -> LinkLost | None:
        """Why the link is down now, or None while it is up."""
        return self._lost

    @property
    def session(self) -> ArdroneSession | None:
        """The protocol session (for diagnostics and tests)."""
        return self._session

    @property
    def decoder(self) -> H264Decoder:
        return self._decoder

    # ---- lifecycle ----------------------------------------------------------------

    async def connect(self) -> None:
        """Wake navdata, configure the drone and start the video.

        Raises:
            LinkLost: no navdata within `config.connect_timeout_s`, or the handshake
                did not finish within `config.handshake_timeout_s` of it.
            CommandRejected: called after `close()`.
        """
        if self._closed:
            raise CommandRejected("this AR.Drone connection was closed: open a new one")
        if self._session is not None:
            return
        loop = asyncio.get_running_loop()
        self._connected = loop.create_future()
        self._session = ArdroneSession(self.config, self._clock.now_s())
        try:
            self._at = await DatagramLink.open(self.host, self.ports.at)
            self._navdata = await DatagramLink.open(self.host, self.ports.navdata, self._on_navdata)
            self._loop_task = loop.create_task(self._run())
            await self._connected
        except BaseException:
            # Nothing answered, or the caller gave up (cancelled): release the sockets.
            await self.close()
            raise
        self._video = VideoStream(
            self.host, self.ports.video, self._on_video_frame, clock=self._clock
        )
        self._video.start()

    async def close(self) -> None:
        """Stop sending and close the sockets (landing first is the caller's business)."""
        if self._closed:
            return
        self._closed = True
        if self._session is not None:
            self._session.close()
        if self._video is not None:
            await self._video.stop()
        task, self._loop_task = self._loop_task, None
        if task is not None and task is not asyncio.current_task():
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
        for link in (self._at, self._navdata):
            if link is not None:
                link.close()
        self._frames.close(self._lost)
        self._telemetry.close(self._lost)

    # ---- Drone requests -----------------------------------------------------------

    def _live(self) -> ArdroneSession:
        if self._lost is not None:
            raise self._lost
        if self._closed:
            raise CommandRejected("the AR.Drone connection is closed")
        if self._session is None:
            raise CommandRejected("the AR.Drone is not connected: call connect() first")
        return self._session

    async def takeoff(self) -> None:
        self._live().takeoff(self._clock.now_s())
        self._pump()

    async def land(self) -> None:
        self._remember_while_lost("land")
        self._live().land(self._clock.now_s())
        self._pump()

    async def emergency(self) -> None:
        self._remember_while_lost("emergency")
        self._live().emergency(self._clock.now_s())
        self._pump()

    def _remember_while_lost(self, request: str) -> None:
        # Safety requests are not forgotten while the link is down: the new session
        # carries them out as soon as the drone answers again.
        if self._lost is not None and self.reconnect and not self._closed:
            if self._after_loss != "emergency":
                self._after_loss = request
            raise LinkLost(f"{self._lost} (it will {request} as soon as it answers again)")

    async def reset(self) -> None:
        self._live().reset(self._clock.now_s())
        self._pump()

    async def flat_trim(self) -> None:
        """AT*FTRIM: tell the landed drone it lies level (done once at connection).

        Raises:
            CommandRejected: not landed. LinkLost: the link is gone.
        """
        self._live().flat_trim(self._clock.now_s())
        self._pump()

    async def calibrate_magnetometer(self) -> None:
        """AT*CALIB: calibrate the compass; the drone turns in place (in flight only).

        Raises:
            CommandRejected: not flying. LinkLost: the link is gone.
        """
        self._live().calibrate_magnetometer(self._clock.now_s())
        self._pump()

    def send(self, command: Command) -> None:
        """Fly `command` (resent every 30 ms; hover once not refreshed for the timeout).

        Raises:
            ValueError: not a Command. LinkLost: the link is gone.
        """
        if not isinstance(command, Command):
            raise ValueError(f"send() takes a Command, got {type(command).__name__}")
        self._live().set_command(command, self._clock.now_s())

    def frames(self) -> AsyncIterator[Frame]:
        return aiter(self._frames)

    def telemetry(self) -> AsyncIterator[Telemetry]:
        return aiter(self._telemetry)

    # ---- the pump -----------------------------------------------------------------

    def _on_navdata(self, data: bytes) -> None:
        if self._session is None:
            return
        self._session.receive_navdata(data, self._clock.now_s())
        self._pump()

    def _pump(self) -> None:
        """Send what the session says is due and handle its events."""
        session = self._session
        if session is None:
            return
        out = session.poll(self._clock.now_s())
        if self._navdata is not None:
            for datagram in out.navdata:
                self._navdata.send(datagram)
        if self._at is not None and out.at:
            for datagram in out.at:
                self._at.send(datagram)
            self.at_sent_s = self._clock.now_s()
        for event in session.events():
            self._handle(event)

    def _handle(self, event: object) -> None:
        match event:
            case NavdataReceived(navdata=nav, time_s=t) if nav.demo is not None:
                self._telemetry.publish(telemetry_from_demo(nav.demo, nav.state, t))
            case Connected(time_s=t):
                if self._connected is not None and not self._connected.done():
                    self._connected.set_result(None)
                elif self._lost is not None:
                    self._restored(t)
            case StateChanged(old=old, new=new):
                _log.info("AR.Drone %s -> %s", old.value if old else "unknown", new.value)
            case ConfigFailed(key=key, value=value):
                _log.warning("the AR.Drone did not acknowledge %s=%s", key, value)
            case BadNavdata(reason=reason):
                _log.debug("navdata dropped: %s", reason)
            case LinkDown(silence_s=silence, during_connect=during_connect, navdata_seen=seen):
                where = f"{self.host} (navdata port {self.ports.navdata})"
                timeout = f"{self.config.connect_timeout_s:g} s"
                if during_connect and not seen:
                    error = LinkLost(
                        f"no answer from an AR.Drone at {where} within {timeout}: is this "
                        "computer on the drone's Wi-Fi network?"
                    )
                elif during_connect:
                    error = LinkLost(
                        f"the AR.Drone at {where} answered but did not accept its "
                        f"configuration within {self.config.handshake_timeout_s:g} s: "
                        "restart the drone and try again"
                    )
                else:
                    error = LinkLost(f"the AR.Drone at {where} stopped answering ({silence:.1f} s)")
                first = self._connected is not None and not self._connected.done()
                if first:
                    assert self._connected is not None
                    self._lost = error
                    self._connected.set_exception(error)
                elif self.reconnect and not self._closed:
                    self._start_again(error)
                    return
                self._lost = error
                self._frames.close(error)
                self._telemetry.close(error)

    def _start_again(self, error: LinkLost) -> None:
        """A new session on the same sockets: numbered from 1, it wakes the drone until
        it answers and takes it as it finds it (session.py)."""
        now_s = self._clock.now_s()
        if self._lost is None:
            _log.warning("%s: reconnecting", error)
            self._lost = error
            self.links_lost += 1
            self.lost_s = now_s
        if self._session is not None:
            self._session.close()
        self._session = ArdroneSession(self.config, now_s)

    def _restored(self, time_s: float) -> None:
        session = self._session
        assert session is not None
        self._lost = None
        self.restored_s = time_s
        state = session.state.value if session.state is not None else "unknown"
        _log.warning("the AR.Drone answers again (%s)", state)
        after, self._after_loss = self._after_loss, None
        if after == "emergency":
            session.emergency(time_s)
        elif after == "land":
            session.land(time_s)

    async def _run(self) -> None:
        while True:
            self._pump()
            session = self._session  # a new one after each loss when reconnecting
            assert session is not None
            deadline = session.next_deadline_s()
            if deadline == float("inf"):
                return
            await self._clock.sleep_until(deadline)

    def _on_video_frame(self, frame: PaveFrame) -> None:
        if self._closed:
            return
        for image in self._decoder.decode(frame):
            time_s = self._capture_clock.capture_time_s(
                frame.header.timestamp_ms, self._clock.now_s()
            )
            self._frames.publish(Frame(frame.header.frame_number, time_s, image))


async def open_ardrone(
    host: str = DEFAULT_HOST,
    *,
    port_base: int | None = None,
    clock: Clock,
    config: ArdroneConfig | None = None,
    reconnect: bool = True,
) -> ArdroneDrone:
    """Connect to an AR.Drone 2.0 (or an emulator) and return it ready, landed.

    host: the drone's address (192.168.1.1 on its own Wi-Fi network). port_base: None
    for the real ports (5554 navdata, 5555 video, 5556 AT); N for N+4, N+5, N+6, as
    `sketchpilot emulate ardrone --port-base N` serves them. reconnect: start again by
    itself after a loss (see `ArdroneDrone`).

    Raises:
        LinkLost: nothing answered, or the handshake did not finish in time.
        ValueError: a bad host or port base.
    """
    ports = ArdronePorts() if port_base is None else ArdronePorts(port_base)
    drone = ArdroneDrone(host, clock=clock, ports=ports, config=config, reconnect=reconnect)
    await drone.connect()
    return drone
