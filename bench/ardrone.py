"""AR.Drone driver and emulator: command-to-motion latency, camera latency, CPU per frame.

Everything runs in one process on loopback: the simulator (its own child process,
paced to the wall clock), the AR.Drone emulator in front of it, and sketchpilot's
AR.Drone driver connected to the emulator, all on one clock.

- Command to motion: `drone.send(Command(pitch=...))` from hover to the first navdata
  (through the driver's telemetry) whose pitch shows the new tilt (past 0.02 rad, a
  sixth of the full 0.21 rad), and the same from the moment the first AT datagram
  after send() left the driver. It includes the driver's 30 ms keep-alive period (the
  first figure only), the simulator's tilt lag (0.15 s time constant) and the 15 Hz
  navdata period. A baseline with the protocol taken out (the
  same command sent to the simulator directly, its own telemetry watched) runs
  interleaved in the same process.
- Camera latency: the simulator's capture time of a frame to the moment the driver
  has decoded it, and the protocol's share of it (emulator receipt -> encode -> PaVE
  -> TCP -> parse -> decode); and the error of the driver's estimate of the capture
  time (`Frame.time_s`, from the PaVE timestamps).
- CPU per frame (thread CPU time): libx264 encode in the emulator and PyAV decode in
  the driver, against a bare encode and decode of the same kind of picture.

    python bench/ardrone.py [--trials N] [--seconds S]
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import time

import numpy as np

from sketchpilot.clock import WallClock
from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState, Frame
from sketchpilot.drone.ardrone.drone import ArdroneDrone, open_ardrone
from sketchpilot.drone.ardrone.pave import FrameType, PaveFrame, PaveHeader
from sketchpilot.drone.ardrone.video import H264Decoder, H264Encoder
from sketchpilot.drone.sim import SimDrone
from sketchpilot.sim.emulate.ardrone import ArdroneEmulator, EmulatorConfig

TILT_THRESHOLD_RAD = 0.02


def summary(name: str, ms: list[float]) -> float:
    if not ms:
        print(f"  {name:<46} no samples")
        return float("nan")
    p50 = statistics.median(ms)
    p95 = float(np.percentile(ms, 95))
    print(f"  {name:<46} p50 {p50:8.2f} ms   p95 {p95:8.2f} ms   (n={len(ms)})")
    return p50


async def hold(drone: ArdroneDrone | SimDrone, command: Command, seconds: float) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        drone.send(command)
        await asyncio.sleep(0.01)


async def time_to_tilt(
    drone: ArdroneDrone | SimDrone, sign: float, timeout_s: float
) -> tuple[float, float]:
    """Seconds from send(), and from the first AT datagram after it (AR.Drone only;
    else from send()), to telemetry showing the tilt (pitch_rad is nose-down +)."""
    start = time.monotonic()
    at_s: float | None = None
    command = Command(pitch=sign * 1.0)
    while time.monotonic() - start < timeout_s:
        drone.send(command)
        sent = getattr(drone, "at_sent_s", start)
        if at_s is None and sent is not None and sent >= start:
            at_s = sent
        telemetry = drone.last_telemetry
        if telemetry is not None and telemetry.pitch_rad * sign > TILT_THRESHOLD_RAD:
            now = time.monotonic()
            return now - start, now - (at_s if at_s is not None else start)
        await asyncio.sleep(0.001)
    raise RuntimeError("the drone never tilted")


def bare_codec_cpu_ms(blocks: list[list[np.ndarray]]) -> tuple[float, float]:
    """Thread CPU ms per frame of a bare libx264 encode and PyAV decode of the same
    pictures: blocks of consecutive frames from across the flight, one GOP each."""
    encode_s = decode_s = 0.0
    encoded = decoded = 0
    for block in blocks:
        encoder = H264Encoder(640, 360, keyframe_interval=30)
        decoder = H264Decoder()
        for i, image in enumerate(block):
            start = time.thread_time()
            units = encoder.encode(image, i / 30)
            encode_s += time.thread_time() - start
            encoded += 1
            for unit in units:
                kind = FrameType.IDR if unit.keyframe else FrameType.P
                header = PaveHeader(frame_number=i, frame_type=kind)
                decoder.decode(PaveFrame(header, unit.payload))
        decode_s += decoder.decode_cpu_s
        decoded += decoder.decoded
    return encode_s / max(encoded, 1) * 1000, decode_s / max(decoded, 1) * 1000


async def main(trials: int, video_seconds: float) -> int:
    clock = WallClock()
    sim = SimDrone(clock=clock, paced=True)
    await sim.connect()
    emulator = ArdroneEmulator(sim, clock=clock, config=EmulatorConfig(port_base=0))
    await emulator.start()
    drone = await open_ardrone("127.0.0.1", port_base=emulator.ports.port_base, clock=clock)
    camera_ms: list[float] = []
    protocol_ms: list[float] = []
    estimate_ms: list[float] = []
    blocks: list[list[np.ndarray]] = []  # 30 consecutive frames out of every 150
    seen = 0

    async def watch_video() -> None:
        async for frame in drone.frames():
            record(frame)

    def record(frame: Frame) -> None:
        # Frame.time_s is the driver's estimate of the capture time: measure the
        # decoded frame's arrival here instead.
        decoded_s = clock.now_s()
        times = emulator.frame_times_s(frame.frame_id)
        if times is None:
            return
        captured_s, received_s = times
        camera_ms.append((decoded_s - captured_s) * 1000)
        protocol_ms.append((decoded_s - received_s) * 1000)
        estimate_ms.append((frame.time_s - captured_s) * 1000)
        nonlocal seen
        if seen % 150 == 0 and len(blocks) < 5:
            blocks.append([])
        if seen % 150 < 30 and blocks and len(blocks[-1]) < 30:
            blocks[-1].append(frame.image)
        seen += 1

    watcher = asyncio.create_task(watch_video())
    try:
        await drone.takeoff()
        deadline = time.monotonic() + 15
        while (t := drone.last_telemetry) is None or t.state is not DroneState.HOVERING:
            if time.monotonic() > deadline:
                raise RuntimeError("the drone did not take off")
            await hold(drone, Command.hover(), 0.05)
        via_protocol: list[float] = []
        from_at: list[float] = []
        direct: list[float] = []
        for i in range(trials):
            sign = 1.0 if i % 2 == 0 else -1.0
            await hold(drone, Command.hover(), 0.8)
            total_s, at_s = await time_to_tilt(drone, sign, 3.0)
            via_protocol.append(total_s * 1000)
            from_at.append(at_s * 1000)
            await hold(drone, Command.hover(), 0.8)
            direct.append((await time_to_tilt(sim, sign, 3.0))[0] * 1000)
        await hold(drone, Command.hover(), max(0.0, video_seconds - 2 * 1.6 * trials))
        await drone.land()
        print("AR.Drone driver + emulator on loopback (simulator paced, one process)")
        print(f"command to motion (send() to telemetry pitch past {TILT_THRESHOLD_RAD} rad):")
        p_ar = summary("send() -> navdata, via AT and the emulator", via_protocol)
        summary("AT datagram sent -> navdata", from_at)
        p_sim = summary("baseline: simulator directly", direct)
        print(f"  ratio protocol / direct (p50): {p_ar / p_sim:.2f}")
        print("camera latency (simulator capture -> decoded in the driver):")
        summary("capture -> decoded", camera_ms)
        summary("of which emulator receipt -> decoded", protocol_ms)
        summary("driver's capture-time estimate - capture", estimate_ms)
        decoder = drone.decoder
        encode_ms = emulator.encode_cpu_s / max(emulator.frames_encoded, 1) * 1000
        decode_ms = decoder.decode_cpu_s / max(decoder.decoded, 1) * 1000
        bare_encode_ms, bare_decode_ms = bare_codec_cpu_ms(blocks)
        print("CPU per frame (thread CPU time, 640x360):")
        print(
            f"  emulator libx264 encode {encode_ms:6.2f} ms (n={emulator.frames_encoded}); "
            f"bare encode {bare_encode_ms:6.2f} ms; ratio {encode_ms / bare_encode_ms:.2f}"
        )
        print(
            f"  driver PyAV decode      {decode_ms:6.2f} ms (n={decoder.decoded}); "
            f"bare decode {bare_decode_ms:6.2f} ms; ratio {decode_ms / bare_decode_ms:.2f}"
        )
        print(f"  decode errors {decoder.errors}, frames sent {emulator.frames_sent}")
    finally:
        watcher.cancel()
        await drone.close()
        await emulator.close()
        await sim.close()
    return 0


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=10, help="tilt trials (default 10)")
    parser.add_argument(
        "--seconds", type=float, default=20.0, help="video measuring time (default 20 s)"
    )
    args = parser.parse_args()
    sys.exit(asyncio.run(main(args.trials, args.seconds)))
