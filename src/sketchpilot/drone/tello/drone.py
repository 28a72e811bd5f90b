"""`TelloDrone`: the `Drone` interface over the Tello SDK.

Commands become ``rc a b c d`` and the state becomes `Telemetry` as `mapping` says (its
docstring holds the sign table and the FRD -> FLU conversion).

A silent link (no state for the link timeout) is reported in `link_lost`; with
`reconnect` the streams stay open and the session sends ``command``, then ``port`` and
``streamon``, until the drone answers. Nothing goes on the sticks meanwhile, so the first
``rc`` after the loss is the control loop's command of that moment, never an old one.

The protocol and the flight phase are the sans-I/O `TelloSession`'s (`phases.py` says
how the phase follows the commands and the heights); this module only does the I/O:
sockets, a timer, futures for replies, decoding the video.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
from collections.abc import AsyncIterator

from sketchpilot.clock import Clock
from sketchpilot.command import Command
from sketchpilot.drone.api import CameraInfo, DroneState, Frame, Telemetry
from sketchpilot.drone.tello import commands as cmds
from sketchpilot.drone.tello.commands import Reply, TelloCommand, TelloCommandError
from sketchpilot.drone.tello.events import (
    CommandDone,
    CommandFailed,
    Event,
    LinkDown,
    PhaseChanged,
    SessionPhase,
    StateReceived,
)
from sketchpilot.drone.tello.mapping import (
    TELLO_FPS,
    TelloConfig,
    rc_from_command,
    telemetry_from_state,
)
from sketchpilot.drone.tello.session import TelloSession
from sketchpilot.drone.tello.transport import TelloAddress, TelloTransport
from sketchpilot.drone.tello.video import (
    FRAME_HEIGHT_PX,
    FRAME_WIDTH_PX,
    H264Decoder,
    VideoReassembler,
)
from sketchpilot.errors import CommandRejected, CommandTimeout, LinkLost
from sketchpilot.latest import Latest

logger = logging.getLogger(__name__)


class TelloDrone:
    """A Tello (or its emulator) behind the `Drone` interface; build it with `open_tello`."""

    def __init__(
        self,
        address: TelloAddress,
        *,
        clock: Clock,
        config: TelloConfig | None = None,
        reconnect: bool = True,
    ) -> None:
        self.address = address
        self.reconnect = reconnect
        self._lost: LinkLost | None = None
        self._reconnecting: asyncio.Task[None] | None = None
        self.config = config if config is not None else TelloConfig()
        self._clock = clock
        self._session = TelloSession(self.config.session)
        self._transport: TelloTransport | None = None
        self._timer: asyncio.Task[None] | None = None
        self._wake = asyncio.Event()
        # When the timer task will next wake by itself (it is woken early when needed).
        self._timer_deadline_s = math.inf
        self._waiters: dict[int, asyncio.Future[Reply]] = {}
        self._frames: Latest[Frame] = Latest()
        self._telemetry: Latest[Telemetry] = Latest()
        self._reassembler = VideoReassembler()
        self._decoder = H264Decoder()
        self._frame_id = 0
        self._closed = False
        self._camera = CameraInfo(FRAME_WIDTH_PX, FRAME_HEIGHT_PX, self.config.hfov_deg, TELLO_FPS)
        self.last_error: Exception | None = None
        """The last failure of a request that returned before its reply (take-off, land)."""

    # -- the Drone interface ------------------------------------------------------

    @property
    def camera(self) -> CameraInfo:
        return self._camera

    @property
    def last_telemetry(self) -> Telemetry | None:
        return self._telemetry.value

    @property
    def phase(self) -> DroneState:
        return self._session.flight_phase

    @property
    def link_lost(self) -> LinkLost | None:
        """Why the link is down while the driver reconnects (None while it is up)."""
        return self._lost

    async def connect(self) -> None:
        """Open the sockets, enter SDK mode, and start the video if configured.

        Safe to call again once connected.

        Raises:
            LinkLost: the sockets cannot be opened, or the link was lost.
            CommandTimeout: the Tello did not answer ``command`` (is this machine on the
                Tello's Wi-Fi?).
            TelloCommandError: the Tello refused ``command``, ``port`` or ``streamon``.
        """
        if self._closed:
            raise CommandRejected("this Tello connection was closed: open a new one")
        if self._session.phase is SessionPhase.CONNECTED:
            return
        if self._session.phase is SessionPhase.LOST:
            raise LinkLost("the link to the Tello was lost; open a new connection")
        if self._transport is None:
            self._transport = await TelloTransport.open(
                self.address,
                on_reply=self._on_reply,
                on_state=self._on_state,
                on_video=self._on_video,
            )
            self._timer = asyncio.create_task(self._run_timer(), name="tello-timer")
        try:
            await self._handshake()
        except BaseException:
            await self.close()
            raise

    async def close(self) -> None:
        """Release the sockets (the drone is not landed first) and end the streams."""
        self._closed = True
        if self._reconnecting is not None:
            self._reconnecting.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._reconnecting
            self._reconnecting = None
        if self._timer is not None:
            self._timer.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await self._timer
            self._timer = None
        if self._transport is not None:
            self._transport.close()
            self._transport = None
        for future in self._waiters.values():
            if not future.done():
                future.set_exception(LinkLost("the Tello connection was closed"))
        self._waiters.clear()
        self._frames.close()
        self._telemetry.close()

    async def takeoff(self) -> None:
        """Send ``takeoff``; the phase is TAKING_OFF until the drone's ``ok``.

        Raises:
            CommandRejected: already in the air, or not connected.
            LinkLost: the link was lost.
        """
        self._session.takeoff(self._clock.now_s())
        self._flush()

    async def land(self) -> None:
        """Stop the sticks and send ``land``; the phase is LANDING until the drone's ``ok``.

        Does nothing unless taking off, flying or hovering (after an emergency stop the
        motors are already off). While the link is down it goes first once the drone
        answers again.
        """
        self._session.land(self._clock.now_s())
        self._flush()

    async def emergency(self) -> None:
        """Stop the motors now (``emergency`` goes ahead of every queued command)."""
        self._dispatch(self._session.emergency(self._clock.now_s()))
        self._flush()

    async def reset(self) -> None:
        """Leave the emergency state (a Tello needs nothing sent for it)."""
        self._session.reset()

    def send(self, command: Command) -> None:
        """Fly `command` (sent as ``rc`` at once); ignored unless flying or hovering.

        Raises:
            ValueError: not a Command. LinkLost: the link was lost.
        """
        if not isinstance(command, Command):
            raise ValueError(f"send() takes a Command, got {type(command).__name__}")
        if self._lost is not None:
            return  # reconnecting: nothing flies until the drone answers again
        if self._session.phase is SessionPhase.LOST:
            raise LinkLost("the link to the Tello was lost")
        values = rc_from_command(command, self.config.max_rc_pct)
        if self._session.fly(values, self._clock.now_s()):
            self._flush()

    def frames(self) -> AsyncIterator[Frame]:
        return self._frames.__aiter__()

    def telemetry(self) -> AsyncIterator[Telemetry]:
        return self._telemetry.__aiter__()

    # -- beyond the interface ----------------------------------------------------------

    async def request(self, command: TelloCommand) -> Reply:
        """Send any command that has a reply (for example ``battery?``) and await it.

        Raises:
            TelloCommandError: the drone answered ``error``.
            CommandTimeout: no reply within the command's deadline.
            CommandRejected, LinkLost: not connected, or the link was lost.
        """
        return await self._submit(command)

    @property
    def ignored_datagrams(self) -> int:
        return self._session.ignored_datagrams

    @property
    def video_errors(self) -> int:
        return self._decoder.errors

    # -- internals ---------------------------------------------------------------------

    def _submit(self, command: TelloCommand) -> asyncio.Future[Reply]:
        request_id = self._session.request(command, self._clock.now_s())
        future = self._future_for(request_id)
        self._flush()
        return future

    def _future_for(self, request_id: int) -> asyncio.Future[Reply]:
        future: asyncio.Future[Reply] = asyncio.get_running_loop().create_future()
        self._waiters[request_id] = future
        return future

    async def _await_reply(self, request_id: int) -> Reply:
        future = self._future_for(request_id)
        self._flush()
        return await future

    def _flush(self) -> None:
        """Send what the session has queued; wake the timer if it must wake earlier."""
        self._send_out()
        deadline_s = self._session.next_deadline_s()
        if deadline_s is not None and deadline_s < self._timer_deadline_s:
            self._wake.set()

    def _send_out(self) -> None:
        datagrams = self._session.datagrams_to_send()
        if self._transport is not None:
            for datagram in datagrams:
                self._transport.send(datagram)

    def _dispatch(self, events: list[Event]) -> None:
        for event in events:
            if isinstance(event, CommandDone):
                future = self._waiters.pop(event.request_id, None)
                if future is not None and not future.done():
                    future.set_result(event.reply)
            elif isinstance(event, CommandFailed):
                future = self._waiters.pop(event.request_id, None)
                if future is not None and not future.done():
                    future.set_exception(event.error)
            elif isinstance(event, StateReceived):
                telemetry = telemetry_from_state(event.state, event.phase, event.time_s)
                self._telemetry.publish(telemetry)
            elif isinstance(event, PhaseChanged):
                logger.log(logging.INFO if event.error is None else logging.WARNING, event.why)
                if event.error is not None:
                    self.last_error = event.error
            elif isinstance(event, LinkDown):
                logger.warning("Tello link lost: no state for %.1f s", event.silence_s)
                error = LinkLost(f"no state from the Tello for {event.silence_s:.1f} s")
                if self.reconnect and not self._closed:
                    self._lost = error
                    if self._reconnecting is None or self._reconnecting.done():
                        self._reconnecting = asyncio.get_running_loop().create_task(
                            self._reconnect(), name="tello-reconnect"
                        )
                else:
                    self._frames.close(error)
                    self._telemetry.close(error)

    def _on_reply(self, data: bytes) -> None:
        self._dispatch(self._session.on_reply(data, self._clock.now_s()))
        self._flush()

    def _on_state(self, data: bytes) -> None:
        self._dispatch(self._session.on_state(data, self._clock.now_s()))

    def _on_video(self, data: bytes) -> None:
        access_unit = self._reassembler.feed(data)
        if access_unit is None:
            return
        for image in self._decoder.decode(access_unit):
            self._frames.publish(Frame(self._frame_id, self._clock.now_s(), image))
            self._frame_id += 1

    async def _handshake(self) -> None:
        """``command``, then ``port`` (non-standard ports) and ``streamon`` (video)."""
        request_id = self._session.connect(self._clock.now_s())
        await self._await_reply(request_id)
        if not self.address.standard_ports:
            assert self._transport is not None
            transport = self._transport
            await self.request(cmds.port(transport.state_port, transport.video_port))
        if self.config.video:
            await self.request(cmds.streamon())

    async def _reconnect(self) -> None:
        """A new session after a loss, until the drone answers (module docstring)."""
        while not self._closed:
            self._wake.set()  # the timer follows the reconnecting session's deadlines
            try:
                await self._handshake()
            except (CommandTimeout, TelloCommandError, CommandRejected, LinkLost) as exc:
                logger.info("the Tello does not answer yet (%s): trying again", exc)
                continue
            logger.warning("Tello link restored")
            self._lost = None
            return

    async def _run_timer(self) -> None:
        while True:
            deadline_s = self._session.next_deadline_s()
            self._timer_deadline_s = math.inf if deadline_s is None else deadline_s
            self._wake.clear()
            waiter = asyncio.ensure_future(self._wake.wait())
            sleeper = (
                None
                if deadline_s is None
                else asyncio.ensure_future(self._clock.sleep_until(deadline_s))
            )
            waits = {waiter} if sleeper is None else {waiter, sleeper}
            try:
                await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
            finally:
                for task in waits:
                    task.cancel()
            self._dispatch(self._session.on_timer(self._clock.now_s()))
            self._send_out()


async def open_tello(
    host: str = cmds.TELLO_HOST,
    *,
    command_port: int = cmds.CONTROL_UDP_PORT,
    state_port: int = cmds.STATE_UDP_PORT,
    video_port: int = cmds.VIDEO_UDP_PORT,
    local_host: str = "0.0.0.0",
    clock: Clock,
    config: TelloConfig | None = None,
    reconnect: bool = True,
) -> TelloDrone:
    """Connect to a Tello and return it as a `Drone`, connected and landed.

    host/command_port: the drone (192.168.10.1:8889 on the Tello's own Wi-Fi).
    state_port/video_port: local ports for its state (8890) and video (11111); 0 picks
    free ones and tells the drone with ``port`` (SDK 2.0+ or the emulator only).
    reconnect: after a lost link, start again by itself (module docstring).

    Raises:
        ValueError: a port out of range or an empty host.
        LinkLost, CommandTimeout, TelloCommandError: as `TelloDrone.connect`.
    """
    address = TelloAddress(host, command_port, state_port, video_port, local_host)
    drone = TelloDrone(address, clock=clock, config=config, reconnect=reconnect)
    await drone.connect()
    return drone
