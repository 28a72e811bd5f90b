"""The simulator's costs: render rate, physics real-time factor, and the main loop's
timing while the simulator streams.

- Render: frames per second of `SimWorld.render()` at 640x360 (image and ground truth),
  and of the image alone, from the default snapshot pose.
- Physics: the real-time factor (simulated seconds per wall second) of a hovering and
  manoeuvring flight with the camera off, with the camera on at 30 fps (in process),
  and of a stepped `SimDrone` (child process) on a `SimClock`, as tests run it.
- Main loop: p50/p99 lateness of a 100 Hz asyncio ticker in this process while a paced
  `SimDrone` streams 30 fps frames into it (each frame is read, as the web page and
  tracker do), against the same ticker with no simulator just before and after, in one
  process.

Goals on a 2-core machine: render >= 30 fps, real-time factor >= 1, ticker p99 <= 5 ms.

    python bench/sim.py [--seconds S]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import statistics
import time

import numpy as np

from sketchpilot.clock import SimClock, WallClock
from sketchpilot.command import Command
from sketchpilot.drone.sim import SimDrone
from sketchpilot.sim.cli import default_snapshot_pose
from sketchpilot.sim.config import SimConfig
from sketchpilot.sim.engine import SimWorld


def percentile(values: list[float], q: float) -> float:
    return float(np.percentile(np.array(values), q))


def bench_render(n: int) -> tuple[float, float]:
    world = SimWorld(SimConfig())
    world.place(default_snapshot_pose())
    camera = world._camera  # the image alone, without ground truth
    assert camera is not None
    for _ in range(5):
        world.render()
    t = time.perf_counter()
    for _ in range(n):
        world.render()
    with_truth = n / (time.perf_counter() - t)
    t = time.perf_counter()
    for _ in range(n):
        camera.render(world.data)
    image_only = n / (time.perf_counter() - t)
    world.close()
    return with_truth, image_only


def scripted_flight(world: SimWorld, seconds: float) -> float:
    """Fly a take-off and a box pattern; the real-time factor."""
    world.takeoff()
    legs = [
        Command.hover(),
        Command(pitch=0.5),
        Command(roll=0.5),
        Command(yaw_rate=0.5),
        Command(pitch=-0.5),
        Command(roll=-0.5),
        Command(vz=0.3),
    ]
    t = time.perf_counter()
    while world.time_s < seconds:
        world.send(legs[int(world.time_s / 2.0) % len(legs)])
        world.advance_to(world.time_s + 0.01)
    return seconds / (time.perf_counter() - t)


async def stepped_drone_rtf(seconds: float) -> float:
    """Real-time factor of a stepped SimDrone driven by a SimClock, 100 Hz commands."""
    clock = SimClock()
    drone = SimDrone(clock=clock, paced=False)
    clock.set_advance(drone.advance_to)
    await drone.connect()
    driver = asyncio.create_task(clock.run())
    await drone.takeoff()
    t = time.perf_counter()
    while clock.now_s() < seconds:
        drone.send(Command(yaw_rate=0.3))
        await clock.sleep(0.01)
    rtf = seconds / (time.perf_counter() - t)
    driver.cancel()
    with contextlib.suppress(asyncio.CancelledError):
        await driver
    await drone.close()
    return rtf


async def ticker_lateness(seconds: float, period_s: float = 0.01) -> list[float]:
    clock = WallClock()
    lateness = []
    deadline = clock.now_s() + period_s
    end = clock.now_s() + seconds
    while deadline < end:
        await clock.sleep_until(deadline)
        lateness.append((clock.now_s() - deadline) * 1000.0)
        deadline += period_s
    return lateness


async def bench_ticker(seconds: float) -> tuple[list[float], list[float], int, float]:
    """(lateness with the simulator, lateness without, frames read, frame span)."""
    idle: list[float] = []
    busy: list[float] = []
    # The idle runs bracket the streaming one (half before, half after), so that a
    # change in the machine's other load shows up on both sides.
    slices = max(2, round(seconds))
    for _ in range(slices // 2):
        idle += await ticker_lateness(1.0)
    drone = SimDrone(clock=WallClock(), paced=True)
    await drone.connect()
    await drone.takeoff()
    frames = 0
    first_t = last_t = 0.0

    async def read_frames() -> None:
        nonlocal frames, first_t, last_t
        async for frame in drone.frames():
            float(frame.image[::8, ::8].mean())  # touch the pixels, as a consumer does
            if frames == 0:
                first_t = frame.time_s
            last_t = frame.time_s
            frames += 1

    reader = asyncio.create_task(read_frames())
    for _ in range(slices):
        busy += await ticker_lateness(1.0)
    reader.cancel()
    await drone.close()
    for _ in range(slices - slices // 2):
        idle += await ticker_lateness(1.0)
    return busy, idle, frames, last_t - first_t


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=10.0, help="ticker run length (s)")
    parser.add_argument("--frames", type=int, default=150, help="frames to render")
    args = parser.parse_args()

    with_truth, image_only = bench_render(args.frames)
    print(
        f"render 640x360: {with_truth:6.1f} fps with ground truth, "
        f"{image_only:6.1f} fps image only  (goal >= 30)"
    )

    rtf_physics = scripted_flight(SimWorld(SimConfig(render=False)), 60.0)
    camera_world = SimWorld(SimConfig())
    rtf_camera = scripted_flight(camera_world, 10.0)
    camera_world.close()
    rtf_drone = asyncio.run(stepped_drone_rtf(10.0))
    print(
        f"physics real-time factor: {rtf_physics:7.1f}x camera off, {rtf_camera:5.2f}x with "
        f"the camera at 30 fps, {rtf_drone:5.2f}x as a stepped SimDrone on a SimClock "
        "(goal >= 1)"
    )

    busy, idle, frames, span = asyncio.run(bench_ticker(args.seconds))
    fps = (frames - 1) / span if span > 0 else 0.0
    p50_b, p99_b = percentile(busy, 50), percentile(busy, 99)
    p50_i, p99_i = percentile(idle, 50), percentile(idle, 99)
    print(
        f"100 Hz ticker lateness while streaming {fps:4.1f} fps: p50 {p50_b:5.2f} ms, "
        f"p99 {p99_b:5.2f} ms, max {max(busy):5.1f} ms  (goal p99 <= 5)"
    )
    print(
        f"100 Hz ticker lateness, no simulator:       p50 {p50_i:5.2f} ms, "
        f"p99 {p99_i:5.2f} ms, max {max(idle):5.1f} ms"
    )
    print(
        f"ratio p99 streaming / idle: {p99_b / p99_i if p99_i > 0 else float('inf'):4.2f}; "
        f"median idle {statistics.median(idle):.2f} ms"
    )


if __name__ == "__main__":
    main()
