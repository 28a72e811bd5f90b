"""Frame-to-command latency of semi-autonomous flight, and the control loop's timing.

The whole stack runs as `sketchpilot serve` runs it, in real time: the simulator in its
own process (paced, 640x360 at 30 fps), the web server on loopback with two "browsers"
watching (each an MJPEG video stream and a WebSocket, clients in this process), the
100 Hz control loop, and `Flight` tracking the ball with the filter tracker while it
collects a dataset at 1 image a second.

Measured, for each phase of one run:

- frame to command: from a frame's arrival in the server process (the drone's frame
  iterator yields it) to the `Command` computed from it reaching `drone.send` (the
  station ticks as soon as the flight has decided), p50 / p99 / max. Also from the frame's
  capture time (rendering and the process hop included).
- the 100 Hz loop's tick lateness (p50 / p99).

Phases: "manual" (no target: the baseline, with the same viewers), then "tracking and
collecting"; the whole run is made twice, with the tracker on the event loop (the
default) and in a worker thread (`FlightParams.track_in_thread`). Goal: frame-to-command
p99 under 5 ms at 640x360. Numbers are noisy on a shared machine; compare the phases of
one run.

    python bench/autopilot.py [--seconds S]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import shutil
import statistics
import tempfile
import time
from collections.abc import AsyncIterator
from pathlib import Path

import aiohttp
import numpy as np
import numpy.typing as npt
from aiohttp.test_utils import TestServer

from sketchpilot.clock import WallClock
from sketchpilot.command import Command
from sketchpilot.control.flight import Flight
from sketchpilot.control.flight_params import FlightParams
from sketchpilot.control.station import StationParams, build_station
from sketchpilot.dataset.collector import DatasetCollector
from sketchpilot.drone.api import DroneState, DroneWrapper, Frame
from sketchpilot.drone.sim import SimDrone
from sketchpilot.geometry import BoxPx
from sketchpilot.vision.factory import make_tracker
from sketchpilot.vision.tracker import Tracker, TrackResult
from sketchpilot.web.app import compose
from sketchpilot.web.auth import Auth

TOKEN = "bench-token-0123456789"


class TimedTracker:
    """A tracker whose update() is timed."""

    def __init__(self, inner: Tracker, spent_ms: list[float]) -> None:
        self._inner = inner
        self._spent_ms = spent_ms

    def init(self, image: npt.NDArray[np.uint8], box_px: BoxPx) -> TrackResult:
        return self._inner.init(image, box_px)

    def update(self, image: npt.NDArray[np.uint8]) -> TrackResult:
        start = time.perf_counter()
        result = self._inner.update(image)
        self._spent_ms.append(1000 * (time.perf_counter() - start))
        return result


class TimedDrone(DroneWrapper):
    """The simulated drone, timing each frame's arrival and each command sent."""

    def __init__(self, drone: SimDrone) -> None:
        super().__init__(drone)
        self.sim = drone
        self.arrival_s: dict[int, float] = {}
        self.flight: Flight | None = None
        self.latencies_ms: list[float] = []
        self.capture_latencies_ms: list[float] = []
        self._last_decision: object = None

    def send(self, command: Command) -> None:
        flight = self.flight
        if flight is not None:
            decision = flight.last_decision
            track = flight.status().track
            if decision is not None and decision is not self._last_decision and track:
                # The first command that carries this frame's decision.
                self._last_decision = decision
                now = time.monotonic()
                arrived = self.arrival_s.get(track.frame_id)
                if arrived is not None:
                    self.latencies_ms.append(1000 * (now - arrived))
                frame = self.sim.last_frame
                if frame is not None and frame.frame_id == track.frame_id:
                    self.capture_latencies_ms.append(1000 * (now - frame.time_s))
        self.inner.send(command)

    async def frames(self) -> AsyncIterator[Frame]:
        async for frame in self.inner.frames():
            # Several readers (the flight, the video, the hub): the first one counts.
            self.arrival_s.setdefault(frame.frame_id, time.monotonic())
            if len(self.arrival_s) > 1000:
                del self.arrival_s[min(self.arrival_s)]
            yield frame


def pct(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, round(q / 100 * len(ordered)) - 1))]


async def watch_video(session: aiohttp.ClientSession, url: str, counter: list[int]) -> None:
    async with session.get(url) as response:
        async for _ in response.content.iter_chunked(65536):
            counter[0] += 1


async def watch_state(session: aiohttp.ClientSession, url: str) -> None:
    async with session.ws_connect(url) as ws:
        async for _ in ws:
            pass


async def run(seconds: float, in_thread: bool) -> None:
    clock = WallClock()
    sim = SimDrone(clock=clock, paced=True)
    drone = TimedDrone(sim)
    await drone.connect()
    rng = np.random.default_rng(0)
    data_dir = Path(tempfile.mkdtemp(prefix="sketchpilot-bench-"))
    tracking_ms: list[float] = []
    core = build_station(
        drone,  # type: ignore[arg-type]
        clock,
        StationParams(flight=FlightParams(track_in_thread=in_thread)),
        tracker_factory=lambda: TimedTracker(make_tracker("filter", rng), tracking_ms),
        collector=DatasetCollector(data_dir),
    )
    flight = core.flight
    assert flight is not None
    drone.flight = flight
    station = compose(core, Auth(TOKEN))
    server = TestServer(station.app, host="127.0.0.1", port=0)
    await server.start_server()
    headers = {"Authorization": f"Bearer {TOKEN}"}
    chunks = [0]
    async with aiohttp.ClientSession(headers=headers) as session:
        viewers = [
            asyncio.create_task(watch_video(session, str(server.make_url("/video.mjpg")), chunks))
            for _ in range(2)
        ] + [
            asyncio.create_task(watch_state(session, str(server.make_url("/ws")))) for _ in range(2)
        ]
        try:
            await drone.takeoff()
            while (t := drone.last_telemetry) is None or t.state is not DroneState.HOVERING:
                await asyncio.sleep(0.1)
            results = {}
            station.loop.lateness.reset()
            await asyncio.sleep(seconds / 2)
            results["manual (baseline)"] = (list(drone.latencies_ms), [], station.loop.lateness)
            lateness_manual = (
                station.loop.lateness.percentile_s(50),
                station.loop.lateness.percentile_s(99),
            )
            truth = sim.last_truth
            assert truth is not None and truth.object("ball").box_px is not None
            flight.select_target(truth.object("ball").box_px, (640, 360), clock.now_s())  # type: ignore[arg-type]
            flight.start_collection("bench", "soccer ball")
            await asyncio.sleep(1.0)
            drone.latencies_ms.clear()
            drone.capture_latencies_ms.clear()
            station.loop.lateness.reset()
            await asyncio.sleep(seconds)
            lateness_tracking = (
                station.loop.lateness.percentile_s(50),
                station.loop.lateness.percentile_s(99),
            )
            lat, cap = drone.latencies_ms, drone.capture_latencies_ms
            del tracking_ms[: -len(lat) or None]
            kept = flight.status().collection
            where = "in a worker thread" if in_thread else "on the event loop"
            print(f"tracking {where}: {len(lat)} frames tracked (mode {flight.mode.name})")
            print("frame to command:")
            print(
                f"  from arrival: p50 {pct(lat, 50):.2f} ms, p99 {pct(lat, 99):.2f} ms, "
                f"max {max(lat, default=float('nan')):.2f} ms (goal p99 < 5 ms)"
            )
            print(
                f"  from capture: p50 {pct(cap, 50):.2f} ms, p99 {pct(cap, 99):.2f} ms "
                "(rendering and the process hop included)"
            )
            print(f"  mean {statistics.fmean(lat) if lat else float('nan'):.2f} ms")
            print(
                f"  of which the tracker's update: p50 {pct(tracking_ms, 50):.2f} ms, "
                f"p99 {pct(tracking_ms, 99):.2f} ms"
            )
            print("100 Hz loop tick lateness:")
            print(
                f"  manual (baseline):      p50 {1000 * lateness_manual[0]:.2f} ms, "
                f"p99 {1000 * lateness_manual[1]:.2f} ms"
            )
            print(
                f"  tracking + collecting:  p50 {1000 * lateness_tracking[0]:.2f} ms, "
                f"p99 {1000 * lateness_tracking[1]:.2f} ms "
                f"(ratio p99 {lateness_tracking[1] / max(lateness_manual[1], 1e-9):.2f})"
            )
            print(
                f"images kept: {kept.images_kept if kept else 0}; "
                f"video chunks read by the 2 viewers: {chunks[0]}"
            )
        finally:
            for task in viewers:
                task.cancel()
            for task in viewers:
                with contextlib.suppress(asyncio.CancelledError, aiohttp.ClientError):
                    await task
            with contextlib.suppress(Exception):
                await drone.land()
            await flight.aclose()
            await server.close()
            await drone.close()
            shutil.rmtree(data_dir, ignore_errors=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="tracking phase length")
    args = parser.parse_args()
    for in_thread in (False, True):
        asyncio.run(run(args.seconds, in_thread))


if __name__ == "__main__":
    main()
