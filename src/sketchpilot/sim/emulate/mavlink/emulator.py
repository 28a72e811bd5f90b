"""The simulator behind MAVLink: `MavlinkEmulator` binds a `MavlinkVehicle` (the rules)
to a UDP socket, to a `Drone` (the simulator process) and to the camera's RTP stream.

- MAVLink: one UDP socket on (host, local_port), sending the vehicle's streams to
  (host, out_port), where PX4 SITL's offboard link sends (14540), and to every address
  heard from in the last 10 s; answers go to their sender.
- Flight: at `control_rate_hz`, and at once on each new setpoint, the vehicle's
  `Intent` becomes simulator requests
  (take-off, land, emergency) and a `Command`: a body velocity flown by feed-forward
  on the airframe's speed at full tilt plus a proportional correction on the measured
  velocity; vertical speed and yaw rate map straight onto the command's fractions.
- Video: the simulator's frames, H.264 by libx264 (zero-latency), RTP to
  (host, video_port), as PX4's simulated cameras send it.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from collections import OrderedDict
from dataclasses import dataclass
from typing import Any

from sketchpilot.clock import Clock, sleep_until_or_set
from sketchpilot.command import Command
from sketchpilot.drone.api import Drone, DroneState
from sketchpilot.drone.ardrone.video import H264Encoder
from sketchpilot.drone.mavlink.mapping import BodyVelocity, body_to_ned, heading_from_yaw
from sketchpilot.drone.mavlink.rtp import RtpPacketizer
from sketchpilot.errors import CommandRejected, LinkLost, SketchpilotError
from sketchpilot.sim.emulate.mavlink.intent import Action, Intent, VehicleConfig
from sketchpilot.sim.emulate.mavlink.streams import Physical
from sketchpilot.sim.emulate.mavlink.vehicle import MavlinkVehicle

_log = logging.getLogger(__name__)

_PEER_MEMORY_S = 10.0
_RESET_AFTER_S = 3.0
_VELOCITY_GAIN = 1.0  # command fraction per (m/s error / max speed)
_CAPTURE_HISTORY = 256


@dataclass(frozen=True, slots=True)
class EmulatorConfig:
    """Where the emulator talks. host: the address for everything (127.0.0.1: this
    computer). local_port: its own MAVLink port (14580 as PX4 SITL; 0: a free one).
    out_port: where it sends first (14540). video_port: where RTP goes (5600).
    video: False sends no video (saves the encoding's CPU). control_rate_hz: how often
    the simulator gets its command."""

    host: str = "127.0.0.1"
    local_port: int = 14580
    out_port: int = 14540
    video_port: int = 5600
    video: bool = True
    control_rate_hz: float = 50.0

    def __post_init__(self) -> None:
        if not isinstance(self.host, str) or not self.host:
            raise ValueError(f"host must be an address, got {self.host!r}")
        if not 0 <= self.local_port <= 65535:
            raise ValueError(f"local port must be in 0..65535, got {self.local_port}")
        for name in ("out_port", "video_port"):
            if not 1 <= getattr(self, name) <= 65535:
                raise ValueError(f"{name.replace('_', ' ')} must be in 1..65535")
        if not 1 <= self.control_rate_hz <= 500:
            raise ValueError(f"control_rate_hz must be in 1..500, got {self.control_rate_hz}")


class _Datagrams(asyncio.DatagramProtocol):
    def __init__(self, on_datagram: Any) -> None:
        self._on_datagram = on_datagram

    def datagram_received(self, data: bytes, addr: tuple[str | Any, ...]) -> None:
        self._on_datagram(data, (str(addr[0]), int(addr[1])))

    def error_received(self, exc: Exception) -> None:
        _log.debug("UDP error: %s", exc)  # nobody listening yet on the out port


class MavlinkEmulator:
    """A PX4 or ArduPilot vehicle on this computer, flying `drone` (the simulator)."""

    def __init__(
        self, drone: Drone, *, clock: Clock, vehicle: VehicleConfig, config: EmulatorConfig
    ) -> None:
        self._drone = drone
        self._clock = clock
        self.config = config
        self.vehicle = MavlinkVehicle(vehicle, clock.now_s())
        airframe = getattr(getattr(drone, "config", None), "airframe", None)
        self._max_speed_m_s = airframe.max_speed_m_s if airframe else 2.0
        self._max_vz_m_s = airframe.max_vz_m_s if airframe else 0.7
        self._max_yaw_rad_s = math.radians(airframe.max_yaw_rate_deg_s) if airframe else 1.75
        self._home: tuple[float, float, float] | None = None
        self._transport: asyncio.DatagramTransport | None = None
        self._video_transport: asyncio.DatagramTransport | None = None
        self._peers: dict[tuple[str, int], float] = {}
        self._tasks: list[asyncio.Task[None]] = []
        self._encoder: H264Encoder | None = None
        self._packetizer = RtpPacketizer()
        self._down_since_s: float | None = None
        self._kick = asyncio.Event()
        self._closed = False
        self.applied: list[tuple[float, BodyVelocity]] = []  # (time, setpoint) flown, newest last
        self.frames_sent = 0
        self.encode_cpu_s = 0.0
        # RTP timestamp -> (the frame's capture time, the simulator's Frame.time_s; when
        # the emulator got it), both on the clock: for latency figures.
        self.capture_s: OrderedDict[int, tuple[float, float]] = OrderedDict()

    @property
    def local_port(self) -> int:
        if self._transport is None:
            raise CommandRejected("the emulator is not started")
        return int(self._transport.get_extra_info("sockname")[1])

    async def start(self) -> None:
        """Bind the socket and serve (the drone must be connected).

        Raises:
            SketchpilotError: the port is taken or the address cannot be bound.
        """
        loop = asyncio.get_running_loop()
        host = self.config.host
        try:
            self._transport, _ = await loop.create_datagram_endpoint(
                lambda: _Datagrams(self._on_datagram), local_addr=(host, self.config.local_port)
            )
            if self.config.video:
                self._video_transport, _ = await loop.create_datagram_endpoint(
                    asyncio.DatagramProtocol, remote_addr=(host, self.config.video_port)
                )
        except OSError as exc:
            await self.close()
            raise SketchpilotError(
                f"cannot use UDP {host}:{self.config.local_port}: {exc.strerror or exc}"
            ) from exc
        self._tasks = [loop.create_task(self._run_control())]
        if self.config.video:
            camera = self._drone.camera
            self._encoder = H264Encoder(camera.width_px, camera.height_px, keyframe_interval=15)
            self._tasks.append(loop.create_task(self._run_video()))

    async def close(self) -> None:
        """Stop: the vehicle falls silent (its heartbeats stop). Safe to call twice."""
        self._closed = True
        for task in self._tasks:
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError, SketchpilotError):
                await task
        self._tasks = []
        for transport in (self._transport, self._video_transport):
            if transport is not None:
                transport.close()

    async def serve_forever(self) -> None:
        """Serve until cancelled, or until the simulator is gone (raises LinkLost)."""
        await asyncio.gather(*self._tasks)

    # ---- MAVLink -------------------------------------------------------------------

    def _on_datagram(self, data: bytes, addr: tuple[str, int]) -> None:
        if self._closed or self._transport is None:
            return
        now_s = self._clock.now_s()
        self._peers[addr] = now_s
        setpoints = self.vehicle.counters.setpoints
        for reply in self.vehicle.receive(data, now_s):
            self._transport.sendto(reply, addr)
        if self.vehicle.counters.setpoints != setpoints:
            self._kick.set()  # fly a new setpoint now, as the autopilot's fast loop would

    def _broadcast(self, datagrams: list[bytes], now_s: float) -> None:
        if self._transport is None:
            return
        for addr, heard_s in list(self._peers.items()):
            if now_s - heard_s > _PEER_MEMORY_S:
                del self._peers[addr]
        targets = {(self.config.host, self.config.out_port), *self._peers}
        for datagram in datagrams:
            for addr in targets:
                self._transport.sendto(datagram, addr)

    # ---- flight --------------------------------------------------------------------

    def physical(self) -> Physical:
        """The simulator's state in the vehicle's terms (NED from the take-off pad)."""
        telemetry = self._drone.last_telemetry
        if telemetry is None:
            return Physical()
        truth = getattr(self._drone, "last_truth", None)
        pose = truth.pose if truth is not None else None
        x, y, z = (pose.x_m, pose.y_m, pose.z_m) if pose is not None else (0.0, 0.0, 0.0)
        if self._home is None:
            self._home = (x, y, z)
        yaw = pose.yaw_rad if pose is not None else telemetry.yaw_rad
        heading = heading_from_yaw(yaw)
        vn, ve = body_to_ned(telemetry.vx_m_s, -telemetry.vy_m_s, heading)
        hx, hy, hz = self._home
        return Physical(
            state=telemetry.state,
            north_m=y - hy,
            east_m=x - hx,
            down_m=-(z - hz),
            vn_m_s=vn,
            ve_m_s=ve,
            vd_m_s=-telemetry.vz_m_s,
            roll_rad=telemetry.roll_rad,
            pitch_rad=-telemetry.pitch_rad,
            heading_rad=heading,
            altitude_m=telemetry.altitude_m,
            battery_pct=telemetry.battery_pct,
        )

    async def _run_control(self) -> None:
        period = 1.0 / self.config.control_rate_hz
        next_s = self._clock.now_s()
        while True:
            now_s = self._clock.now_s()
            physical = self.physical()
            out, intent = self.vehicle.poll(now_s, physical)
            self._broadcast(out, now_s)
            try:
                await self._fly(intent, physical, now_s)
            except LinkLost:
                _log.warning("the simulator is gone: the emulated vehicle stops")
                raise
            next_s = max(next_s + period, self._clock.now_s())
            self._kick.clear()
            await sleep_until_or_set(self._clock, next_s, self._kick)

    async def _fly(self, intent: Intent, p: Physical, now_s: float) -> None:
        drone = self._drone
        for action in intent.actions:
            try:
                if action is Action.TAKEOFF:
                    await drone.takeoff()
                elif action is Action.LAND:
                    await drone.land()
                else:
                    await drone.emergency()
            except CommandRejected as exc:
                _log.info("the simulator refused %s: %s", action.value, exc)
        down = p.state in (DroneState.CRASHED, DroneState.EMERGENCY) and not self.vehicle.armed
        if not down:
            self._down_since_s = None
        elif self._down_since_s is None:
            self._down_since_s = now_s
        elif now_s - self._down_since_s > _RESET_AFTER_S:
            # Picked up and put back on its pad, as a pilot would after a crash.
            self._down_since_s = None
            with contextlib.suppress(CommandRejected):
                await drone.reset()
        if intent.velocity is not None:
            self.applied = [*self.applied[-63:], (now_s, intent.velocity)]
        drone.send(self._command_for(intent.velocity))

    def _command_for(self, velocity: BodyVelocity | None) -> Command:
        if velocity is None:
            return Command.hover()
        telemetry = self._drone.last_telemetry
        forward = telemetry.vx_m_s if telemetry is not None else 0.0
        right = -telemetry.vy_m_s if telemetry is not None else 0.0
        top = self._max_speed_m_s
        pitch = (velocity.forward_m_s + _VELOCITY_GAIN * (velocity.forward_m_s - forward)) / top
        roll_right = (velocity.right_m_s + _VELOCITY_GAIN * (velocity.right_m_s - right)) / top
        return Command.clamped(
            roll=-roll_right,
            pitch=pitch,
            vz=-velocity.down_m_s / self._max_vz_m_s,
            yaw_rate=-velocity.yaw_rate_rad_s / self._max_yaw_rad_s,
        )

    # ---- video ---------------------------------------------------------------------

    async def _run_video(self) -> None:
        encoder = self._encoder
        assert encoder is not None
        async for frame in self._drone.frames():
            received_s = self._clock.now_s()
            transport = self._video_transport
            if transport is None or transport.is_closing():
                return
            start = time.thread_time()
            units = encoder.encode(frame.image, frame.time_s)
            self.encode_cpu_s += time.thread_time() - start
            for unit in units:
                packets = self._packetizer.packetize(unit.payload, frame.time_s)
                stamp = int.from_bytes(packets[0][4:8], "big") if packets else 0
                self.capture_s[stamp] = (frame.time_s, received_s)
                while len(self.capture_s) > _CAPTURE_HISTORY:
                    self.capture_s.popitem(last=False)
                for packet in packets:
                    transport.sendto(packet)
                self.frames_sent += 1
