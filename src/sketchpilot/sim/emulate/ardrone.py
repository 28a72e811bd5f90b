"""`sketchpilot emulate ardrone`: the simulator behind the Parrot AR.Drone 2.0 protocol.

Written to the protocol (SDK 2.0 and the developer guide), not to sketchpilot's driver,
so that AR.Drone client software (node-ar-drone, ardrone_autonomy, the SDK examples)
can fly it. The drone-side protocol rules live in `sketchpilot.drone.ardrone.peer`;
this module binds them to sockets and to a `Drone` (the simulator):

- UDP `at` port (5556): AT commands, parsed by the same codec as the driver's. REF
  take-off / land / emergency become takeoff(), land(), emergency() / reset() on the
  simulator; PCMD is flown through `send()`, rescaled from the configured maxima
  (control:euler_angle_max, control_vz_max, control_yaw) to the simulator's own.
- UDP `navdata` port (5554): any datagram (the wake, `01 00 00 00`) makes its sender
  the navdata client. It gets bootstrap packets (headers only) until it sets
  `general:navdata_demo`; then, with TRUE, demo + vision_detect (or the options of
  `general:navdata_options`) at `navdata_rate_hz` (15 Hz), with FALSE every option at
  `full_navdata_rate_hz` (200 Hz; options the simulator has no data for are zeros).
  Checksums are correct; state bits follow the flight (flying, ACK, watchdog, com
  lost, emergency, low battery).
- TCP `video` port (5555): the simulator's front camera, H.264 by libx264 (zero-latency
  tuning, 640x360), one PaVE frame (64-byte header) per picture. A new viewer gets an
  IDR frame first; a viewer that cannot keep up skips to the next IDR frame.
- TCP `control` port (5559): the configuration as text after AT*CTRL=<s>,4,0.
- Watchdog: no AT command for 2 s: hover; 2 s more: land (`peer.py`).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import math
import random
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
import numpy.typing as npt

from sketchpilot.clock import Clock, WallClock
from sketchpilot.command import Command
from sketchpilot.drone.api import Drone, DroneState, Frame
from sketchpilot.drone.ardrone.at import Pcmd
from sketchpilot.drone.ardrone.config import DEFAULT_PORT_BASE, ArdronePorts
from sketchpilot.drone.ardrone.pave import FrameType, PaveHeader, encode_frame
from sketchpilot.drone.ardrone.peer import ArdronePeer, FlightIntent, Limits
from sketchpilot.drone.ardrone.signs import pcmd_to_command
from sketchpilot.drone.ardrone.video import H264Encoder
from sketchpilot.errors import CommandRejected, LinkLost, SketchpilotError, UsageError

_log = logging.getLogger(__name__)

VIDEO_WIDTH_PX = 640
VIDEO_HEIGHT_PX = 360
# A viewer with more than this unsent is behind: it skips frames until the next IDR.
_MAX_VIDEO_BACKLOG_BYTES = 512 * 1024
_CAPTURE_HISTORY = 256


@dataclass(frozen=True, slots=True)
class EmulatorConfig:
    """Where the emulator listens and how it paces itself.

    host: the address to bind (127.0.0.1: this computer only). port_base: the AR.Drone
    ports are port_base + 4 (navdata), + 5 (video), + 6 (AT), + 9 (control); 5550 gives
    the real ones, 0 picks free ports. navdata_rate_hz: the demo-mode rate (15 Hz on
    the real drone); full_navdata_rate_hz: the full-mode rate (200 Hz).
    control_rate_hz: how often commands are passed to the simulator.
    link_timeout_s / land_after_s: the watchdog (hover, then land).
    keyframe_interval: frames between IDR frames.
    """

    host: str = "127.0.0.1"
    port_base: int = DEFAULT_PORT_BASE
    navdata_rate_hz: float = 15.0
    full_navdata_rate_hz: float = 200.0
    control_rate_hz: float = 50.0
    link_timeout_s: float = 2.0
    land_after_s: float = 2.0
    keyframe_interval: int = 30

    def __post_init__(self) -> None:
        if not isinstance(self.host, str) or not self.host:
            raise ValueError(f"host must be an address, got {self.host!r}")
        if self.port_base != 0:
            ArdronePorts(self.port_base)  # validates the range
        rates = ("navdata_rate_hz", "full_navdata_rate_hz", "control_rate_hz")
        for name in (*rates, "link_timeout_s", "land_after_s"):
            value = getattr(self, name)
            if not math.isfinite(value) or value <= 0:
                raise ValueError(f"{name} must be positive, got {value!r}")
        if any(getattr(self, name) > 500 for name in rates):
            raise ValueError("navdata and control rates must be at most 500 Hz")
        if not 1 <= self.keyframe_interval <= 300:
            raise ValueError(f"keyframe_interval must be in 1..300, got {self.keyframe_interval}")


def limits_of(drone: Drone) -> Limits:
    """What a full command asks of `drone`: the simulator's airframe maxima, or the
    AR.Drone defaults for a drone that does not say."""
    airframe = getattr(getattr(drone, "config", None), "airframe", None)
    if airframe is None:
        return Limits()
    return Limits(
        euler_angle_max_rad=math.radians(airframe.max_tilt_deg),
        vz_max_m_s=airframe.max_vz_m_s,
        yaw_rate_max_rad_s=math.radians(airframe.max_yaw_rate_deg_s),
    )


class _Datagrams(asyncio.DatagramProtocol):
    def __init__(self, on_datagram: Any) -> None:
        self._on_datagram = on_datagram

    def datagram_received(self, data: bytes, addr: tuple[str | Any, ...]) -> None:
        self._on_datagram(data, addr)

    def error_received(self, exc: Exception) -> None:
        _log.debug("UDP error: %s", exc)


class _Viewer:
    def __init__(self, writer: asyncio.StreamWriter) -> None:
        self.writer = writer
        self.synced = False  # has had an IDR frame: P-frames may follow


class ArdroneEmulator:
    """An AR.Drone 2.0 on this computer, flying `drone` (see the module docstring).

    `start()` binds the ports and starts serving; `close()` stops (the drone itself is
    the caller's to close). `ports` says where it listens.
    """

    def __init__(
        self,
        drone: Drone,
        *,
        clock: Clock,
        config: EmulatorConfig | None = None,
        limits: Limits | None = None,
    ) -> None:
        self._drone = drone
        self._clock = clock
        self.config = config if config is not None else EmulatorConfig()
        self._backend_limits = limits if limits is not None else limits_of(drone)
        self.peer = ArdronePeer(
            clock.now_s(),
            link_timeout_s=self.config.link_timeout_s,
            land_after_s=self.config.land_after_s,
        )
        self._ports: ArdronePorts | None = None
        self._transports: list[asyncio.BaseTransport] = []
        self._servers: list[asyncio.Server] = []
        self._tasks: list[asyncio.Task[None]] = []
        self._navdata_client: tuple[str, int] | None = None
        self._navdata_transport: asyncio.DatagramTransport | None = None
        self._viewers: list[_Viewer] = []
        self._controls: list[asyncio.StreamWriter] = []
        self._encoder = H264Encoder(
            VIDEO_WIDTH_PX, VIDEO_HEIGHT_PX, keyframe_interval=self.config.keyframe_interval
        )
        self._stream_position = 0
        # frame_id -> (capture time, time the emulator got it), both on the clock.
        self._capture_s: OrderedDict[int, tuple[float, float]] = OrderedDict()
        self._frames_seen = 0
        self._control_running = False  # the control loop has started passing commands on
        self._closed = False
        self.frames_sent = 0
        self.encode_cpu_s = 0.0
        self.frames_encoded = 0

    # ---- lifecycle ----------------------------------------------------------------

    @property
    def ports(self) -> ArdronePorts:
        if self._ports is None:
            raise CommandRejected("the emulator is not started")
        return self._ports

    async def bind(self) -> None:
        """Bind the ports (free ones when port_base is 0), before the drone is connected.

        Until `start()`, the drone is not touched: clients already get bootstrap navdata.

        Raises:
            SketchpilotError: a port is taken or the address cannot be bound.
        """
        if self._ports is not None:
            return
        if self.config.port_base:
            await self._bind(ArdronePorts(self.config.port_base))
        else:
            rng = random.Random()
            for attempt in range(50):
                try:
                    await self._bind(ArdronePorts(rng.randrange(20000, 60000, 10)))
                    break
                except SketchpilotError:
                    if attempt == 49:
                        raise

    async def start(self, *, boot_timeout_s: float = 30.0) -> None:
        """Bind the ports if not yet done, wait for the (connected) drone's first
        telemetry, and serve it.

        Raises:
            SketchpilotError: a port is taken or the address cannot be bound.
            LinkLost: the drone sent no telemetry within `boot_timeout_s`.
        """
        if self._closed:
            raise CommandRejected("this emulator was closed: make a new one")
        await self.bind()
        if self._tasks:
            return
        # Like the real drone's boot: demo navdata needs a state to report.
        if self._drone.last_telemetry is None:
            try:
                await asyncio.wait_for(anext(aiter(self._drone.telemetry())), boot_timeout_s)
            except (TimeoutError, StopAsyncIteration) as exc:
                raise LinkLost(f"the drone sent no telemetry within {boot_timeout_s:g} s") from exc
        loop = asyncio.get_running_loop()
        self._tasks = [
            loop.create_task(self._run_control()),
            loop.create_task(self._run_navdata()),
            loop.create_task(self._run_video()),
        ]

    async def _bind(self, ports: ArdronePorts) -> None:
        loop = asyncio.get_running_loop()
        host = self.config.host
        opened: list[asyncio.BaseTransport] = []
        servers: list[asyncio.Server] = []
        what = ""
        try:
            what = f"UDP port {ports.at} (AT commands)"
            at, _ = await loop.create_datagram_endpoint(
                lambda: _Datagrams(self._on_at), local_addr=(host, ports.at)
            )
            opened.append(at)
            what = f"UDP port {ports.navdata} (navdata)"
            nav, _ = await loop.create_datagram_endpoint(
                lambda: _Datagrams(self._on_navdata_wake), local_addr=(host, ports.navdata)
            )
            opened.append(nav)
            what = f"TCP port {ports.video} (video)"
            servers.append(await asyncio.start_server(self._on_viewer, host, ports.video))
            what = f"TCP port {ports.control} (configuration)"
            servers.append(await asyncio.start_server(self._on_control, host, ports.control))
        except OSError as exc:
            for transport in opened:
                transport.close()
            for server in servers:
                server.close()
            reason = exc.strerror or str(exc)
            raise SketchpilotError(f"cannot listen on {host} {what}: {reason}") from exc
        self._navdata_transport = nav
        self._transports, self._servers, self._ports = opened, servers, ports

    async def close(self) -> None:
        """Stop serving: close every socket and end the tasks (safe to call twice)."""
        self._closed = True
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError, SketchpilotError):
                await task
        self._tasks = []
        for transport in self._transports:
            transport.close()
        self._transports = []
        for writer in [v.writer for v in self._viewers] + self._controls:
            writer.close()
        self._viewers, self._controls = [], []
        for server in self._servers:
            server.close()
            with contextlib.suppress(OSError):
                await server.wait_closed()
        self._servers = []

    async def serve_forever(self) -> None:
        """Serve until cancelled, or until the simulator is gone (raises LinkLost)."""
        await asyncio.gather(*self._tasks)

    def frame_times_s(self, frame_id: int) -> tuple[float, float] | None:
        """For a recent frame: when the simulator captured it (its Frame.time_s) and
        when the emulator received it, on the emulator's clock (for latency figures)."""
        return self._capture_s.get(frame_id)

    # ---- AT and navdata -----------------------------------------------------------

    def _on_at(self, data: bytes, addr: tuple[Any, ...]) -> None:
        now_s = self._clock.now_s()
        self.peer.receive_at(data, now_s)
        if b"PCMD" in data and self._control_running:
            # Fly a new command at once rather than at the next control tick; the REF
            # edges (take-off, landing, emergency) wait for the tick.
            with contextlib.suppress(SketchpilotError):
                self._drone.send(self._command_for(self.peer.pcmd(now_s)))
        if self.peer.pop_config_request():
            for writer in self._controls:
                writer.write(self.peer.config_text())

    def _on_navdata_wake(self, data: bytes, addr: tuple[Any, ...]) -> None:
        client = (str(addr[0]), int(addr[1]))
        if client != self._navdata_client:
            _log.info("navdata client %s:%d", *client)
        self._navdata_client = client
        self._send_navdata()

    def _send_navdata(self) -> None:
        if self._navdata_client is None or self._navdata_transport is None:
            return
        packet = self.peer.navdata(
            self._drone.last_telemetry, self._clock.now_s(), num_frames=self._frames_seen
        )
        self._navdata_transport.sendto(packet, self._navdata_client)

    async def _run_navdata(self) -> None:
        next_s = self._clock.now_s()
        while True:
            full = not self.peer.bootstrap and not self.peer.demo_mode
            rate_hz = self.config.full_navdata_rate_hz if full else self.config.navdata_rate_hz
            next_s = max(next_s + 1.0 / rate_hz, self._clock.now_s())
            await self._clock.sleep_until(next_s)
            self._send_navdata()

    # ---- flight -------------------------------------------------------------------

    async def _run_control(self) -> None:
        period = 1.0 / self.config.control_rate_hz
        next_s = self._clock.now_s()
        while True:
            try:
                await self._fly(self.peer.poll(self._clock.now_s()))
            except LinkLost:
                _log.warning("the simulator is gone: the emulated drone stops")
                raise
            next_s = max(next_s + period, self._clock.now_s())
            await self._clock.sleep_until(next_s)

    async def _fly(self, intent: FlightIntent) -> None:
        drone = self._drone
        telemetry = drone.last_telemetry
        state = telemetry.state if telemetry is not None else DroneState.LANDED
        try:
            if intent.emergency_toggles % 2:
                if state in (DroneState.EMERGENCY, DroneState.CRASHED):
                    await drone.reset()
                else:
                    await drone.emergency()
                return
            if intent.takeoffs and state is DroneState.LANDED:
                await drone.takeoff()
            elif (intent.landings or intent.land_now) and (
                state.airborne or state is DroneState.TAKING_OFF
            ):
                await drone.land()
        except CommandRejected as exc:
            _log.info("the simulator refused: %s", exc)
        self._control_running = True
        drone.send(self._command_for(intent.pcmd))

    def _command_for(self, pcmd: Pcmd) -> Command:
        command = self._scaled(pcmd_to_command(pcmd))
        telemetry = self._drone.last_telemetry
        altitude_m = telemetry.altitude_m if telemetry is not None else 0.0
        if command.vz > 0 and altitude_m >= self.peer.limits.altitude_max_m:
            command = command.replace(vz=0.0)  # control:altitude_max is a ceiling
        return command

    def _scaled(self, command: Command) -> Command:
        """The wire fractions (of the configured maxima) as fractions of the simulator's."""
        wire, sim = self.peer.limits, self._backend_limits
        tilt = wire.euler_angle_max_rad / sim.euler_angle_max_rad
        return Command.clamped(
            roll=command.roll * tilt,
            pitch=command.pitch * tilt,
            vz=command.vz * wire.vz_max_m_s / sim.vz_max_m_s,
            yaw_rate=command.yaw_rate * wire.yaw_rate_max_rad_s / sim.yaw_rate_max_rad_s,
        )

    # ---- video --------------------------------------------------------------------

    async def _on_viewer(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        viewer = _Viewer(writer)
        self._viewers.append(viewer)
        self._encoder.request_keyframe()
        _log.info("video viewer %s", writer.get_extra_info("peername"))
        try:
            while await reader.read(4096):
                pass  # a viewer has nothing to say; wait for it to hang up
        except OSError:
            pass
        finally:
            if viewer in self._viewers:
                self._viewers.remove(viewer)
            writer.close()

    async def _on_control(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        self._controls.append(writer)
        try:
            while await reader.read(4096):
                pass
        except OSError:
            pass
        finally:
            if writer in self._controls:
                self._controls.remove(writer)
            writer.close()

    async def _run_video(self) -> None:
        async for frame in self._drone.frames():
            self._frames_seen += 1
            self._capture_s[frame.frame_id] = (frame.time_s, self._clock.now_s())
            while len(self._capture_s) > _CAPTURE_HISTORY:
                self._capture_s.popitem(last=False)
            if self._viewers:
                self._stream(frame)

    def _stream(self, frame: Frame) -> None:
        image = _fit(frame.image)
        start = time.thread_time()
        encoded = self._encoder.encode(image, frame.time_s)
        self.encode_cpu_s += time.thread_time() - start
        self.frames_encoded += 1
        for unit in encoded:
            header = PaveHeader(
                header_size=64,
                encoded_stream_width=VIDEO_WIDTH_PX,
                encoded_stream_height=(VIDEO_HEIGHT_PX + 15) // 16 * 16,
                display_width=VIDEO_WIDTH_PX,
                display_height=VIDEO_HEIGHT_PX,
                frame_number=frame.frame_id & 0xFFFFFFFF,
                timestamp_ms=round(frame.time_s * 1000) & 0xFFFFFFFF,
                frame_type=FrameType.IDR if unit.keyframe else FrameType.P,
                stream_byte_position_lw=self._stream_position & 0xFFFFFFFF,
                stream_byte_position_uw=(self._stream_position >> 32) & 0xFFFFFFFF,
                stream_id=1,  # H.264 360p
                header1_size=unit.sps_size,
                header2_size=unit.pps_size,
                advertised_size=len(unit.payload),
            )
            self._stream_position += len(unit.payload)
            data = encode_frame(header, unit.payload)
            for viewer in list(self._viewers):
                transport = viewer.writer.transport
                if transport.is_closing():
                    continue
                if transport.get_write_buffer_size() > _MAX_VIDEO_BACKLOG_BYTES:
                    viewer.synced = False  # behind: skip to the next IDR frame
                    self._encoder.request_keyframe()
                    continue
                if unit.keyframe:
                    viewer.synced = True
                if viewer.synced:
                    viewer.writer.write(data)
                    self.frames_sent += 1


def _fit(image: npt.NDArray[np.uint8]) -> npt.NDArray[np.uint8]:
    if image.shape[:2] == (VIDEO_HEIGHT_PX, VIDEO_WIDTH_PX):
        return image
    resized = cv2.resize(image, (VIDEO_WIDTH_PX, VIDEO_HEIGHT_PX), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(resized, dtype=np.uint8)


# ---- command line ---------------------------------------------------------------------


def register_emulator(subparsers: argparse._SubParsersAction[Any]) -> None:
    parser = subparsers.add_parser(
        "ardrone",
        help="a simulated Parrot AR.Drone 2.0 (AT commands, navdata, PaVE/H.264 video)",
        description=(
            "Run the simulator behind the Parrot AR.Drone 2.0 protocol: AT commands on UDP "
            "port 5556, navdata on UDP 5554 (to whoever sends the wake datagram), H.264 video "
            "in PaVE frames on TCP 5555. AR.Drone client software on this computer can fly it: "
            "point it at the address below instead of 192.168.1.1, for example "
            "`sketchpilot serve --drone ardrone --ardrone-host 127.0.0.1`. Stop with Ctrl-C."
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
        default=DEFAULT_PORT_BASE,
        metavar="N",
        help="serve navdata on port N+4, video on N+5, AT commands on N+6 and the "
        "configuration on N+9 (default 5550: the drone's own 5554, 5555, 5556, 5559; "
        "0 picks free ports)",
    )
    parser.add_argument(
        "--sim-seed", type=int, default=0, metavar="N", help="seed for the simulator's noise"
    )
    parser.set_defaults(func=_run_cli)


def _run_cli(args: argparse.Namespace) -> int:
    try:
        config = EmulatorConfig(host=args.host, port_base=args.port_base)
    except ValueError as exc:
        raise UsageError(str(exc).replace("port base", "--port-base")) from exc
    if args.sim_seed < 0:
        raise UsageError(f"--sim-seed must not be negative, got {args.sim_seed}")
    return asyncio.run(_serve(config, args.sim_seed))


async def _serve(config: EmulatorConfig, seed: int) -> int:
    from sketchpilot.drone.sim import SimDrone
    from sketchpilot.sim.config import SimConfig

    clock = WallClock()
    sim = SimDrone(SimConfig(seed=seed), clock=clock, paced=True)
    emulator = ArdroneEmulator(sim, clock=clock, config=config)
    try:
        await emulator.bind()  # a taken port fails here, before the simulator starts
        await sim.connect()
        await emulator.start()
        ports = emulator.ports
        print(
            f"AR.Drone emulator on {config.host}: AT commands on UDP {ports.at}, navdata on "
            f"UDP {ports.navdata}, video on TCP {ports.video}. Ctrl-C stops it.",
            flush=True,
        )
        await emulator.serve_forever()
    finally:
        await emulator.close()
        await sim.close()
    return 0
