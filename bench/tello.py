"""Tello driver and emulator: command round trip, camera latency, CPU per frame.

Everything runs in one process on loopback UDP: the simulator (its own child process,
paced to the wall clock), the Tello emulator in front of it, and sketchpilot's Tello
driver connected to the emulator.

- Command round trip: `TelloDrone.request(battery?)` (session, transport, emulator
  reply) against a bare asyncio UDP echo on loopback, interleaved one for one.
- Camera latency: the simulator's capture time of a frame to the moment the driver has
  decoded it, split into simulator -> emulator (render and hand-over), emulator
  (re-scale to 960x720, H.264 encode, 1460-byte datagrams) and the rest (loopback,
  reassembly, decode).
- CPU per frame (process CPU time, all threads): the driver's path (reassemble, decode,
  convert to BGR) against a bare PyAV decode of the same access unit; the emulator's
  path (re-scale, encode, packetize) against a bare encode of the same image.

    python bench/tello.py [--n N] [--seconds S]
"""

from __future__ import annotations

import argparse
import asyncio
import socket
import statistics
import sys
import time
from collections.abc import Callable
from typing import cast

import av
import cv2
import numpy as np
import numpy.typing as npt

from sketchpilot.clock import WallClock
from sketchpilot.drone.sim import SimDrone
from sketchpilot.drone.tello import TelloDrone, open_tello
from sketchpilot.drone.tello import commands as cmds
from sketchpilot.drone.tello.video import (
    FRAME_HEIGHT_PX,
    FRAME_WIDTH_PX,
    H264Decoder,
    H264Encoder,
    VideoReassembler,
    packetize,
)
from sketchpilot.sim.emulate.tello import (
    TelloEmulator,
    TelloEmulatorConfig,
    split_parameter_sets,
    tello_sim_config,
)


def summary(name: str, ms: list[float]) -> float:
    p50 = statistics.median(ms)
    p99 = float(np.percentile(ms, 99))
    print(f"  {name:<44} p50 {p50:8.3f} ms   p99 {p99:8.3f} ms   (n={len(ms)})")
    return p50


class _Echo(asyncio.DatagramProtocol):
    def connection_made(self, transport: asyncio.BaseTransport) -> None:
        self.transport = cast(asyncio.DatagramTransport, transport)

    def datagram_received(self, data: bytes, addr: tuple[str | int, ...]) -> None:
        self.transport.sendto(data, addr)


class _EchoClient(asyncio.DatagramProtocol):
    def __init__(self) -> None:
        self.waiter: asyncio.Future[bytes] | None = None

    def datagram_received(self, data: bytes, addr: tuple[str | int, ...]) -> None:
        if self.waiter is not None and not self.waiter.done():
            self.waiter.set_result(data)


async def round_trips(drone: TelloDrone, n: int) -> tuple[list[float], list[float]]:
    loop = asyncio.get_running_loop()
    server, _ = await loop.create_datagram_endpoint(_Echo, local_addr=("127.0.0.1", 0))
    port = server.get_extra_info("sockname")[1]
    client_transport, client = await loop.create_datagram_endpoint(
        _EchoClient, remote_addr=("127.0.0.1", port), family=socket.AF_INET
    )
    tello_ms: list[float] = []
    echo_ms: list[float] = []
    try:
        for _ in range(n):
            start = time.perf_counter()
            await drone.request(cmds.battery())
            tello_ms.append((time.perf_counter() - start) * 1e3)
            client.waiter = loop.create_future()
            start = time.perf_counter()
            client_transport.sendto(b"battery?")
            await client.waiter
            echo_ms.append((time.perf_counter() - start) * 1e3)
    finally:
        client_transport.close()
        server.close()
    return tello_ms, echo_ms


async def camera_latency(
    drone: TelloDrone, emulator: TelloEmulator, seconds: float
) -> dict[str, list[float]]:
    decoded: dict[int, float] = {}

    async def collect() -> None:
        async for frame in drone.frames():
            decoded[frame.frame_id] = frame.time_s

    task = asyncio.create_task(collect())
    await asyncio.sleep(seconds)
    task.cancel()
    timings = list(emulator.video_timings)
    parts: dict[str, list[float]] = {"total": [], "sim": [], "emulator": [], "rest": []}
    for frame_id, decoded_s in decoded.items():
        if frame_id >= len(timings):
            continue
        t = timings[frame_id]
        parts["total"].append((decoded_s - t.capture_s) * 1e3)
        parts["sim"].append((t.received_s - t.capture_s) * 1e3)
        parts["emulator"].append((t.sent_s - t.received_s) * 1e3)
        parts["rest"].append((decoded_s - t.sent_s) * 1e3)
    return parts


def cpu_ms(fn: Callable[[], object]) -> float:
    start = time.process_time()
    fn()
    return (time.process_time() - start) * 1e3


def cpu_per_frame(images: list[npt.NDArray[np.uint8]]) -> None:
    encoder = H264Encoder()
    bare_encoder = H264Encoder()
    units: list[bytes] = []
    emulator_ms: list[float] = []
    bare_encode_ms: list[float] = []
    for image in images:

        def emulate_one(image: npt.NDArray[np.uint8] = image) -> None:
            big = cv2.resize(image, (FRAME_WIDTH_PX, FRAME_HEIGHT_PX))
            unit = encoder.encode(big)
            units.append(unit)
            for piece in split_parameter_sets(unit):
                list(packetize(piece))

        emulator_ms.append(cpu_ms(emulate_one))
        big = cv2.resize(image, (FRAME_WIDTH_PX, FRAME_HEIGHT_PX))
        bare_encode_ms.append(cpu_ms(lambda big=big: bare_encoder.encode(big)))
    reassembler = VideoReassembler()
    decoder = H264Decoder()
    bare = av.CodecContext.create("h264", "r")
    driver_ms: list[float] = []
    bare_decode_ms: list[float] = []
    for unit in units:
        datagrams = [d for piece in split_parameter_sets(unit) for d in packetize(piece)]

        def drive_one(datagrams: list[bytes] = datagrams) -> None:
            for datagram in datagrams:
                access_unit = reassembler.feed(datagram)
                if access_unit is not None:
                    decoder.decode(access_unit)

        driver_ms.append(cpu_ms(drive_one))
        bare_decode_ms.append(cpu_ms(lambda unit=unit: bare.decode(av.Packet(unit))))
    print(f"CPU per frame ({len(images)} simulator frames re-scaled to 960x720):")
    driver = summary("driver: reassemble + decode + BGR", driver_ms)
    bare_dec = summary("baseline: bare PyAV decode", bare_decode_ms)
    emulate = summary("emulator: re-scale + encode + packetize", emulator_ms)
    bare_enc = summary("baseline: bare x264 encode", bare_encode_ms)
    print(f"  ratio driver / bare decode    {driver / max(bare_dec, 1e-6):6.2f}")
    print(f"  ratio emulator / bare encode  {emulate / max(bare_enc, 1e-6):6.2f}")


async def main(n: int, seconds: float) -> int:
    clock = WallClock()
    sim = SimDrone(tello_sim_config(), clock=clock, paced=True)
    emulator = TelloEmulator(
        sim, clock=clock, config=TelloEmulatorConfig(command_port=0), truth=lambda: sim.last_truth
    )
    await emulator.start()
    drone = await open_tello(
        "127.0.0.1", command_port=emulator.port, state_port=0, video_port=0, clock=clock
    )
    try:
        await asyncio.wait_for(anext(drone.frames()), 10)
        print(f"Command round trip, {n} times, interleaved:")
        tello_ms, echo_ms = await round_trips(drone, n)
        tello = summary("battery? through driver and emulator", tello_ms)
        echo = summary("baseline: bare UDP echo on loopback", echo_ms)
        print(f"  ratio                          {tello / max(echo, 1e-6):6.2f}")
        print(f"Camera latency over {seconds:g} s (simulator capture -> decoded frame):")
        parts = await camera_latency(drone, emulator, seconds)
        summary("total", parts["total"])
        summary("simulator render -> emulator", parts["sim"])
        summary("emulator: re-scale, encode, send", parts["emulator"])
        summary("loopback, reassembly, decode", parts["rest"])
        images: list[npt.NDArray[np.uint8]] = []
        async for frame in sim.frames():
            images.append(frame.image)
            if len(images) >= 90:
                break
    finally:
        await drone.close()
        await emulator.close()
    print(f"  decoder errors {drone.video_errors}, ignored datagrams {drone.ignored_datagrams}")
    cpu_per_frame(images)
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, default=200, help="command round trips (default 200)")
    parser.add_argument(
        "--seconds", type=float, default=5.0, help="video time for the latency (default 5)"
    )
    args = parser.parse_args()
    if args.n < 1 or args.seconds <= 0:
        parser.error("--n must be at least 1 and --seconds positive")
    sys.exit(asyncio.run(main(args.n, args.seconds)))
