"""MAVLink driver and emulator: command-to-vehicle latency, camera latency, CPU per frame.

One process on loopback: the simulator (its own child process, paced to the wall
clock), the PX4 emulator in front of it, and sketchpilot's MAVLink driver connected to
it, all on one clock; the vehicle is flown up and held in OFFBOARD first.

- Command to vehicle: `drone.send(Command(pitch=...))` to (a) the emulator receiving the
  SET_POSITION_TARGET_LOCAL_NED that carries it and (b) the emulator applying it to the
  simulator (its next 50 Hz control tick). Both include the driver's 20 Hz setpoint
  period, as MAVSDK's offboard plugin streams. Beside it, in the same run and loop: a
  bare pymavlink round trip (encode a setpoint, UDP, decode, answer, UDP, decode).
- Camera latency: the simulator's capture time of a frame to the moment the driver
  hands it out decoded, and the protocol's share of it (emulator receipt -> libx264
  -> RTP over UDP -> depacketize -> PyAV -> the driver's frames()).
- CPU per frame: the driver's video path (RTP depacketizing and PyAV decode) against a
  bare PyAV decode of the same pictures, both over the same recorded stream.

    python bench/mavlink.py [--trials N] [--seconds S]
"""

from __future__ import annotations

import argparse
import asyncio
import math
import socket
import statistics
import sys
import time
from typing import Any

import av
import numpy as np

from sketchpilot.clock import WallClock
from sketchpilot.command import Command
from sketchpilot.drone.ardrone.video import H264Encoder
from sketchpilot.drone.mavlink import MavlinkConfig, MavlinkDrone
from sketchpilot.drone.mavlink.rtp import RtpDepacketizer, RtpPacketizer
from sketchpilot.drone.mavlink.video import RtpVideoDecoder
from sketchpilot.drone.mavlink.wire import MAV, Flavour
from sketchpilot.drone.sim import SimDrone
from sketchpilot.errors import LinkLost
from sketchpilot.sim.emulate.mavlink import EmulatorConfig, MavlinkEmulator, VehicleConfig


def summary(name: str, ms: list[float]) -> float:
    if not ms:
        print(f"  {name:<52} no samples")
        return math.nan
    p50 = statistics.median(ms)
    p99 = float(np.percentile(ms, 99))
    print(f"  {name:<52} p50 {p50:7.2f} ms   p99 {p99:7.2f} ms   (n={len(ms)})")
    return p50


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


class _Echo(asyncio.DatagramProtocol):
    """The far end of the bare round trip: decode with pymavlink, answer a HEARTBEAT."""

    def __init__(self) -> None:
        self.parser = MAV.MAVLink(None)
        self.out = MAV.MAVLink(None, srcSystem=1, srcComponent=1)
        self.transport: Any = None

    def connection_made(self, transport: Any) -> None:
        self.transport = transport

    def datagram_received(self, data: bytes, addr: Any) -> None:
        for _ in self.parser.parse_buffer(data) or []:
            self.transport.sendto(
                MAV.MAVLink_heartbeat_message(2, 12, 0, 0, 4, 3).pack(self.out), addr
            )


class _Client(asyncio.DatagramProtocol):
    def __init__(self) -> None:
        self.parser = MAV.MAVLink(None)
        self.answer: asyncio.Future[float] | None = None

    def datagram_received(self, data: bytes, addr: Any) -> None:
        if self.parser.parse_buffer(data) and self.answer is not None and not self.answer.done():
            self.answer.set_result(time.monotonic())


async def bare_round_trip() -> float:
    loop = asyncio.get_running_loop()
    echo, _ = await loop.create_datagram_endpoint(_Echo, local_addr=("127.0.0.1", 0))
    client_transport, client = await loop.create_datagram_endpoint(
        _Client, remote_addr=echo.get_extra_info("sockname")
    )
    out = MAV.MAVLink(None, srcSystem=255, srcComponent=190)
    try:
        client.answer = loop.create_future()
        msg = MAV.MAVLink_set_position_target_local_ned_message(
            0, 1, 1, 8, 1479, 0, 0, 0, 0.3, 0, 0, 0, 0, 0, 0, 0
        )
        sent = time.monotonic()
        client_transport.sendto(msg.pack(out))
        return (await asyncio.wait_for(client.answer, 1.0) - sent) * 1000
    finally:
        client_transport.close()
        echo.close()


async def fly_up(drone: MavlinkDrone, emulator: MavlinkEmulator) -> None:
    await drone.takeoff()
    deadline = time.monotonic() + 30
    while emulator.vehicle.mode_name != "OFFBOARD":
        if time.monotonic() > deadline:
            raise SystemExit("the vehicle did not reach OFFBOARD within 30 s")
        await asyncio.sleep(0.05)


async def command_latency(
    drone: MavlinkDrone, emulator: MavlinkEmulator, trials: int
) -> tuple[list[float], list[float], list[float]]:
    received: list[tuple[float, float]] = []  # (time, forward m/s) of each setpoint heard
    vehicle = emulator.vehicle
    receive = vehicle.receive

    def watched(datagram: bytes, now_s: float) -> list[bytes]:
        replies = receive(datagram, now_s)
        setpoint = vehicle._setpoint  # the bench's look inside: when it arrived, and what
        if setpoint is not None and setpoint.time_s == now_s:
            received.append((now_s, setpoint.velocity.forward_m_s))
        return replies

    vehicle.receive = watched  # type: ignore[method-assign]
    to_wire: list[float] = []
    to_sim: list[float] = []
    bare: list[float] = []
    limit = drone.config.limits.horizontal_m_s
    for k in range(trials):
        pitch = 0.2 if k % 2 == 0 else -0.2  # back and forth: the vehicle stays put
        wanted = pitch * limit
        mark = len(received)
        sent = time.monotonic()
        drone.send(Command(pitch=pitch))
        wire_s = sim_s = None
        while time.monotonic() - sent < 1.0 and (wire_s is None or sim_s is None):
            for t, forward in received[mark:]:
                if wire_s is None and abs(forward - wanted) < 1e-3:
                    wire_s = t
            if sim_s is None:
                hits = [
                    t
                    for t, v in emulator.applied
                    if t >= sent and abs(v.forward_m_s - wanted) < 1e-3
                ]
                sim_s = hits[0] if hits else None
            await asyncio.sleep(0.0005)
        if wire_s is not None:
            to_wire.append((wire_s - sent) * 1000)
        if sim_s is not None:
            to_sim.append((sim_s - sent) * 1000)
        for _ in range(10):  # keep it refreshed a while, as the page does at 100 Hz
            drone.send(Command(pitch=pitch))
            await asyncio.sleep(0.02)
        bare.append(await bare_round_trip())
    drone.send(Command.hover())
    return to_wire, to_sim, bare


async def camera_latency(
    drone: MavlinkDrone, emulator: MavlinkEmulator, clock: WallClock, seconds: float
) -> tuple[list[float], list[float]]:
    """(capture -> decoded, emulator receipt -> decoded) in ms, per frame."""
    latencies: list[float] = []
    protocol: list[float] = []
    end = time.monotonic() + seconds
    frames = aiter(drone.frames())
    while time.monotonic() < end:
        frame = await asyncio.wait_for(anext(frames), 5.0)
        now_s = clock.now_s()
        stamp = drone.rtp_timestamp_of(frame.frame_id)
        times = emulator.capture_s.get(stamp) if stamp is not None else None
        if times is not None:
            latencies.append((now_s - times[0]) * 1000)
            protocol.append((now_s - times[1]) * 1000)
    return latencies, protocol


async def record_stream(sim: SimDrone, count: int) -> list[bytes]:
    """RTP packets of `count` simulator frames, encoded and packetized as the emulator does."""
    camera = sim.camera
    encoder = H264Encoder(camera.width_px, camera.height_px, keyframe_interval=15)
    packetizer = RtpPacketizer()
    packets: list[bytes] = []
    frames = aiter(sim.frames())
    for _ in range(count):
        frame = await anext(frames)
        for unit in encoder.encode(frame.image, frame.time_s):
            packets += packetizer.packetize(unit.payload, frame.time_s)
    return packets


def cpu_per_frame(packets: list[bytes]) -> tuple[float, float, int]:
    """(driver ms, bare PyAV ms) of CPU per decoded frame, and the frame count."""
    decoder = RtpVideoDecoder()
    start = time.thread_time()
    decoded = sum(len(decoder.feed(p)) for p in packets)
    driver_ms = (time.thread_time() - start) * 1000 / max(1, decoded)
    depacketizer = RtpDepacketizer()
    whole = [unit.payload for p in packets for unit in depacketizer.feed(p)]
    codec = av.CodecContext.create("h264", "r")
    codec.thread_type = "SLICE"
    start = time.thread_time()
    bare = 0
    for payload in whole:
        for picture in codec.decode(av.Packet(payload)):
            picture.to_ndarray(format="bgr24")
            bare += 1
    bare_ms = (time.thread_time() - start) * 1000 / max(1, bare)
    return driver_ms, bare_ms, decoded


async def main(trials: int, seconds: float) -> int:
    clock = WallClock()
    sim = SimDrone(clock=clock, paced=True)
    await sim.connect()
    gcs_port, video_port = free_port(), free_port()
    emulator = MavlinkEmulator(
        sim,
        clock=clock,
        vehicle=VehicleConfig(flavour=Flavour.PX4, video_port=video_port, takeoff_altitude_m=1.0),
        config=EmulatorConfig(local_port=0, out_port=gcs_port, video_port=video_port),
    )
    await emulator.start()
    drone = MavlinkDrone(MavlinkConfig(url=f"udpin://127.0.0.1:{gcs_port}"), clock=clock)
    try:
        await drone.connect()
        await fly_up(drone, emulator)
        print(f"MAVLink (PX4 emulator, {trials} commands, {seconds:g} s of video):")
        to_wire, to_sim, bare = await command_latency(drone, emulator, trials)
        summary("send() -> setpoint received by the vehicle", to_wire)
        summary("send() -> setpoint applied to the simulator", to_sim)
        summary("bare pymavlink round trip (same loop)", bare)
        camera, protocol = await camera_latency(drone, emulator, clock, seconds)
        summary("camera: capture -> decoded frame in the driver", camera)
        summary("  of which emulator receipt -> decoded (the protocol)", protocol)
        await drone.land()
        packets = await record_stream(sim, 150)
        driver_ms, bare_ms, frames = cpu_per_frame(packets)
        print(
            f"  CPU per frame ({frames} frames 640x360): driver {driver_ms:.2f} ms, bare PyAV "
            f"decode {bare_ms:.2f} ms, ratio {driver_ms / bare_ms:.2f}"
        )
        encode_ms = 1000 * emulator.encode_cpu_s / max(1, emulator.frames_sent)
        print(
            f"  emulator: libx264 encode {encode_ms:.2f} ms/frame; driver: "
            f"{drone.decoder.errors} undecodable, "
            f"{drone.decoder.depacketizer.lost_pictures} lost pictures"
        )
        print(f"  the vehicle said: {'; '.join(drone.status_texts)}")
    except LinkLost as exc:
        print(f"  stopped: {exc} (a machine too loaded to run the loop in time?)")
        return 1
    finally:
        await drone.close()
        await emulator.close()
        await sim.close()
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=100, help="commands to time (default 100)")
    parser.add_argument("--seconds", type=float, default=10.0, help="video to time (default 10 s)")
    args = parser.parse_args()
    sys.exit(asyncio.run(main(args.trials, args.seconds)))
