"""A long flight: is anything leaking, and does the loop keep its timing?

`sketchpilot serve` on the simulator runs in a child process (as a user runs it) with
its flight (tracking, dataset collection) on; this process is the crowd around it:
10 MJPEG viewers and 3 WebSocket clients. One of them pilots: take off, select a box in
the middle of the camera view (tracked from then on), start a collection, and strafe
left and right in turn every 20 s (the target stays in view; the autopilot holds yaw and
altitude on it); it selects again whenever the track is lost. The other two read.

Printed at the start and every minute, for the server process: resident memory (MB),
open file descriptors, asyncio tasks, threads; the track, collection and video figures.
Then the loop's p99 lateness over the first and the last five minutes (or halves of a
shorter run) and their ratio. "Loop" is a 100 Hz probe task in the server's event loop,
which also runs the control loop: every sample is kept, so the p99 is exact (the
server's own figure is over its last 1000 ticks only; it is printed too).

Goal for 30 minutes: memory growth under 20 MB after the first minute, no growth in
descriptors, tasks or threads, loop p99 ratio under 1.3.

    python bench/soak.py --minutes N
"""

from __future__ import annotations

import argparse
import array
import asyncio
import bisect
import contextlib
import multiprocessing as mp
import os
import signal
import statistics
import tempfile
import threading
import time
from collections.abc import Sequence
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Any

import aiohttp

TOKEN = "soak-token-0123456789abcdef"
VIEWERS = 10
WATCHERS = 2


# --- the server (child process) -------------------------------------------------------


def _proc_status(field: str) -> int:
    with open("/proc/self/status", encoding="ascii") as status:
        for line in status:
            if line.startswith(field + ":"):
                return int(line.split()[1])
    return 0


def _serve_child(conn: Connection, data_dir: str, minutes: float) -> None:
    asyncio.run(_serve(conn, Path(data_dir), minutes))


async def _serve(conn: Connection, data_dir: Path, minutes: float) -> None:
    import dataclasses

    from sketchpilot.clock import WallClock
    from sketchpilot.drone.factory import DroneHandle
    from sketchpilot.drone.sim import SimDrone
    from sketchpilot.sim.config import AirframeParams, SimConfig
    from sketchpilot.web.auth import Auth
    from sketchpilot.web.cli import ServeOptions, serve

    clock = WallClock()
    # The simulated battery lasts 12 minutes, as an AR.Drone's does; a long flight gets
    # one that outlasts the run, so the whole run is spent flying and tracking.
    airframe = AirframeParams.load()
    battery_s = max(airframe.battery_life_s, 60.0 * (minutes + 5.0))
    config = SimConfig(airframe=dataclasses.replace(airframe, battery_life_s=battery_s))
    handle = DroneHandle(SimDrone(config, clock=clock, paced=True))
    options = ServeOptions("127.0.0.1", 0, Auth(TOKEN), 0.5, data_dir)
    # Compact arrays, 8 bytes a sample: the probe's 200 samples a second as Python floats
    # in lists (32 bytes each) were ~0.4 MB a minute of the server's own growth.
    lateness_s = array.array("d")
    times_s = array.array("d")  # when each sample was taken, from the first
    began_s = time.monotonic()

    async def probe() -> None:
        next_s = time.monotonic()
        while True:
            next_s += 0.01
            await asyncio.sleep(max(0.0, next_s - time.monotonic()))
            lateness_s.append(max(0.0, time.monotonic() - next_s))
            times_s.append(time.monotonic() - began_s)
            if time.monotonic() - next_s > 0.01:
                next_s = time.monotonic()

    async def report() -> None:
        while True:
            request = await asyncio.to_thread(conn.recv)
            start_s, end_s = request  # a window of the run, in seconds from its start
            first = bisect.bisect_left(times_s, start_s)
            last = bisect.bisect_left(times_s, end_s) if end_s is not None else len(times_s)
            window = lateness_s[first:last]
            conn.send(
                {
                    "rss_mb": _proc_status("VmRSS") / 1024,
                    "fds": len(os.listdir("/proc/self/fd")),
                    "tasks": len(asyncio.all_tasks()),
                    "threads": threading.active_count(),
                    "os_threads": _proc_status("Threads"),
                    "samples": len(lateness_s),
                    "probe_mb": (lateness_s.itemsize * len(lateness_s) * 2) / 2**20,
                    "elapsed_s": time.monotonic() - began_s,
                    "p99_ms": 1000 * _percentile(window, 99) if window else 0.0,
                }
            )

    await serve(
        handle,
        options,
        clock,
        out=open(os.devnull, "w"),  # noqa: SIM115 (the child's whole life)
        on_ready=conn.send,
        tasks=[("probe", probe), ("report", report)],
        tracker_seed=0,
    )


def _percentile(values: Sequence[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, round(q / 100 * len(ordered)) - 1))]


# --- the crowd (this process) ---------------------------------------------------------


async def _viewer(http: aiohttp.ClientSession, base: str, counts: list[int], i: int) -> None:
    while True:
        with contextlib.suppress(aiohttp.ClientError, asyncio.TimeoutError):
            async with http.get(f"{base}/video.mjpg") as response:
                async for chunk in response.content.iter_any():
                    counts[i] += chunk.count(b"--")
        await asyncio.sleep(1.0)


async def _watcher(http: aiohttp.ClientSession, base: str, latest: dict[str, Any]) -> None:
    async with http.ws_connect(f"{base}/ws", headers={"Origin": base}) as ws:
        async for msg in ws:
            if msg.type == aiohttp.WSMsgType.TEXT and '"type":"state"' in msg.data:
                latest["watcher_states"] = latest.get("watcher_states", 0) + 1


async def _pilot(http: aiohttp.ClientSession, base: str, latest: dict[str, Any]) -> None:
    async with http.ws_connect(f"{base}/ws", headers={"Origin": base}) as ws:

        async def listen() -> None:
            async for msg in ws:
                if msg.type == aiohttp.WSMsgType.TEXT:
                    obj = msg.json()
                    if obj.get("type") == "state":
                        latest["state"] = obj

        listener = asyncio.create_task(listen())
        await ws.send_json({"type": "button", "action": "takeoff"})
        while latest.get("state", {}).get("drone_state") not in ("hovering", "flying"):
            await asyncio.sleep(0.2)
        await asyncio.sleep(2.0)
        collecting = False
        side = 1.0
        step = 0
        while True:
            state = latest["state"]
            track = state.get("track")
            if not track or not track.get("ok"):
                await ws.send_json({"type": "target", "box_px": [280, 140, 80, 80]})
                await asyncio.sleep(1.0)
            if not collecting:
                await ws.send_json({"type": "collect", "action": "start", "label": "soak"})
                collecting = True
            if step % 20 == 0:
                side = -side
            # A short strafe, refreshed as the page refreshes a held stroke.
            stroke = {
                "type": "stroke",
                "pad": "translate",
                "points": [[0.5, 0.5], [0.5 + 0.15 * side, 0.5]],
            }
            await ws.send_json({**stroke, "phase": "start" if step % 20 == 0 else "move"})
            await asyncio.sleep(1.0)
            step += 1
            if state.get("drone_state") in ("landed", "crashed", "emergency"):
                await ws.send_json({"type": "button", "action": "reset"})
                await ws.send_json({"type": "button", "action": "takeoff"})
                latest["restarts"] = latest.get("restarts", 0) + 1
                await asyncio.sleep(5.0)
        listener.cancel()


def _ask(conn: Connection, start_s: float = 0.0, end_s: float | None = None) -> dict[str, Any]:
    conn.send((start_s, end_s))
    answer: dict[str, Any] = conn.recv()
    return answer


def _line(minute: int, stats: dict[str, Any], latest: dict[str, Any], frames: list[int]) -> str:
    state = latest.get("state", {})
    collection = state.get("collection") or {}
    track = state.get("track") or {}
    return (
        f"{minute:>4}  {stats['rss_mb']:8.1f}  {stats['fds']:4d}  {stats['tasks']:5d}  "
        f"{stats['threads']:3d}/{stats['os_threads']:<3d}  {state.get('drone_state', '-'):>9}  "
        f"{'yes' if track.get('ok') else 'no':>5}  {collection.get('images_kept', '-')!s:>6}  "
        f"{state.get('video_fps', 0.0):5.1f}  {min(frames):6d}  "
        f"{state.get('loop_p99_ms', 0.0):6.2f}"
    )


async def _crowd(conn: Connection, base: str, minutes: float) -> list[dict[str, Any]]:
    latest: dict[str, Any] = {}
    frames = [0] * VIEWERS
    headers = {"Authorization": f"Bearer {TOKEN}"}
    samples: list[dict[str, Any]] = []
    async with aiohttp.ClientSession(headers=headers) as http:
        tasks = [asyncio.create_task(_viewer(http, base, frames, i)) for i in range(VIEWERS)]
        tasks += [asyncio.create_task(_watcher(http, base, latest)) for _ in range(WATCHERS)]
        tasks.append(asyncio.create_task(_pilot(http, base, latest)))
        print(
            "min    RSS(MB)   fds  tasks  thr/os      state  track  images    fps  "
            "frames  p99(ms, server's last 10 s)"
        )
        start = time.monotonic()
        for minute in range(int(minutes) + 1):
            await asyncio.sleep(max(0.0, start + 60 * minute - time.monotonic()))
            stats = await asyncio.to_thread(_ask, conn)
            samples.append(stats)
            print(_line(minute, stats, latest, frames), flush=True)
            for task in tasks:
                if task.done() and task.exception() is not None:
                    raise RuntimeError("a soak client failed") from task.exception()
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
    print(f"restarts after a landing or crash: {latest.get('restarts', 0)}")
    return samples


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=30.0, help="how long (default 30)")
    args = parser.parse_args()
    if args.minutes < 2:
        parser.error("--minutes must be at least 2")
    ctx = mp.get_context("spawn")
    ours, theirs = ctx.Pipe()
    with tempfile.TemporaryDirectory(prefix="soak-") as data_dir:
        child = ctx.Process(target=_serve_child, args=(theirs, data_dir, args.minutes))
        child.start()
        try:
            link = ours.recv()
            base = link.split("/?")[0]
            samples = asyncio.run(_crowd(ours, base, args.minutes))
            total_s = _ask(ours)["elapsed_s"]
            span_s = min(300.0, total_s / 2)
            first = _ask(ours, 0.0, span_s)["p99_ms"]
            last = _ask(ours, total_s - span_s, None)["p99_ms"]
            one = samples[1]
            probe_mb = samples[-1]["probe_mb"] - one["probe_mb"]
            print(
                f"\nmemory growth after minute 1: {samples[-1]['rss_mb'] - one['rss_mb']:+.1f} MB "
                f"(goal < 20 MB over 30 min; the probe's own samples: {probe_mb:+.1f} MB); "
                f"fds {one['fds']} -> {samples[-1]['fds']}, "
                f"tasks {one['tasks']} -> {samples[-1]['tasks']}, threads "
                f"{one['os_threads']} -> {samples[-1]['os_threads']} (goal: no growth)"
            )
            print(
                f"loop p99 (100 Hz probe in the server's event loop), first {span_s / 60:.1f} "
                f"min: {first:.2f} ms, last {span_s / 60:.1f} min: {last:.2f} ms, "
                f"ratio {last / first if first else float('nan'):.2f} (goal < 1.3)"
            )
            rss = [s["rss_mb"] for s in samples[1:]]
            print(
                f"RSS after minute 1: median {statistics.median(rss):.1f} MB, max {max(rss):.1f} MB"
            )
        finally:
            # As Ctrl-C: serve lands, writes its logs and releases the simulator.
            if child.pid is not None and child.is_alive():
                os.kill(child.pid, signal.SIGINT)
            child.join(20)
            if child.is_alive():
                child.terminate()
                child.join(10)


if __name__ == "__main__":
    main()
