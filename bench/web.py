"""The web interface's costs: glass-to-glass latency, MJPEG fan-out, loop timing.

The server runs in a child process of its own (as `sketchpilot serve` does) with a
synthetic 640x360 camera at `--fps` (30 by default) whose every frame carries its
capture time, drawn into its top rows as 40 black or white 16-px blocks (milliseconds
of the wall clock). Measured:

- glass to glass: Chromium opens the real page; a script copies the page's video
  `<img>` into a canvas at every animation frame, reads the time stamp back from the
  pixels, and takes `Date.now()` minus the stamp for every new frame: median and p95.
- fan-out: 1, 4 and 10 MJPEG viewers (HTTP clients in this process): frames each one
  receives per second, and the server process's CPU (a share of one core), against the
  same server with no viewer.
- the 100 Hz control loop's p50/p99 tick lateness in the server during each phase, and
  with 10 viewers while one more client floods the WebSocket with stroke messages (the
  rate limit drops them; the loop must keep its timing).
- a crowd: `--crowd` (200) idle WebSocket clients (in a process of their own) beside
  the 10 viewers, against one client with the 10 viewers: how long the crowd took to
  connect, the size of the state message, the server's CPU and loop lateness, how long
  `/api/state` takes, and Stop to zero command: a client holds a stroke, presses Stop,
  and times until it is sent a state with the zero command (median and worst).

Goals on this machine: median glass-to-glass under 50 ms, 10 viewers at the full frame
rate, loop p99 lateness under 5 ms, with the crowd too, and Stop to zero command under
50 ms. The numbers are noisy on a shared machine; compare phases of one run.

    python bench/web.py [--seconds S] [--fps F] [--crowd N] [--chromium PATH]
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing as mp
import os
import statistics
import time
from collections.abc import AsyncIterator
from multiprocessing.connection import Connection
from typing import Any

import aiohttp
import cv2
import numpy as np
import numpy.typing as npt
from aiohttp import web

from sketchpilot.clock import WallClock
from sketchpilot.command import Command
from sketchpilot.control.arbiter import Arbiter
from sketchpilot.control.station import Station
from sketchpilot.drone.api import CameraInfo, DroneState, Frame, Telemetry
from sketchpilot.events import EventBus
from sketchpilot.latest import Latest
from sketchpilot.web.app import compose
from sketchpilot.web.auth import Auth
from sketchpilot.web.video import BOUNDARY

TOKEN = "bench-token-0123456789"
STAMP_BITS = 40
STAMP_BLOCK_PX = 16
CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    "--disable-quic",
]


# --- the server side ------------------------------------------------------------------


def draw_stamp(image: npt.NDArray[np.uint8], time_ms: int) -> None:
    """Write `time_ms` (mod 2**40) into the top row of blocks, most significant bit first."""
    value = time_ms % (1 << STAMP_BITS)
    for bit in range(STAMP_BITS):
        on = (value >> (STAMP_BITS - 1 - bit)) & 1
        x = bit * STAMP_BLOCK_PX
        image[:STAMP_BLOCK_PX, x : x + STAMP_BLOCK_PX] = 255 if on else 0


class StampCamera:
    """A `Drone` that only hovers and films: textured frames stamped with their time."""

    def __init__(self, clock: WallClock, fps: float) -> None:
        self._clock = clock
        self._fps = fps
        self._camera = CameraInfo(640, 360, 80.0, fps)
        rng = np.random.default_rng(7)
        # A texture that compresses like a real scene (about 30 KB per JPEG at q80).
        noise = rng.integers(0, 256, (360, 640, 3), dtype=np.uint8)
        self._background = cv2.GaussianBlur(noise, (0, 0), 3.0)
        self._frames: Latest[Frame] = Latest()
        self._telemetry: Latest[Telemetry] = Latest()
        self._task: asyncio.Task[None] | None = None

    @property
    def camera(self) -> CameraInfo:
        return self._camera

    @property
    def last_telemetry(self) -> Telemetry | None:
        return self._telemetry.value

    async def connect(self) -> None:
        self._task = asyncio.create_task(self._film())

    async def close(self) -> None:
        if self._task is not None:
            self._task.cancel()

    async def takeoff(self) -> None:
        pass

    async def land(self) -> None:
        pass

    async def emergency(self) -> None:
        pass

    async def reset(self) -> None:
        pass

    def send(self, command: Command) -> None:
        pass

    def frames(self) -> AsyncIterator[Frame]:
        return self._frames.__aiter__()

    def telemetry(self) -> AsyncIterator[Telemetry]:
        return self._telemetry.__aiter__()

    async def _film(self) -> None:
        period_s = 1.0 / self._fps
        next_s = self._clock.now_s()
        frame_id = 0
        while True:
            await self._clock.sleep_until(next_s)
            next_s += period_s
            image = self._background.copy()
            draw_stamp(image, int(time.time() * 1000))
            now_s = self._clock.now_s()
            frame_id += 1
            self._frames.publish(Frame(frame_id, now_s, image))
            self._telemetry.publish(Telemetry(now_s, DroneState.HOVERING, 100.0, 1.0))


def _serve_child(conn: Connection, fps: float) -> None:
    asyncio.run(_serve(conn, fps))


async def _serve(conn: Connection, fps: float) -> None:
    clock = WallClock()
    drone = StampCamera(clock, fps)
    await drone.connect()
    station = compose(
        Station(drone, clock, Arbiter(), EventBus()),  # type: ignore[arg-type]
        Auth(TOKEN),
    )
    loop, video = station.loop, station.video
    runner = web.AppRunner(station.app, access_log=None)
    await runner.setup()
    site = web.TCPSite(runner, "127.0.0.1", 0)
    await site.start()
    conn.send(int(runner.addresses[0][1]))
    cpu0, wall0, frames0 = os.times(), time.monotonic(), 0
    while True:
        command = await asyncio.to_thread(conn.recv)
        if command == "reset":
            loop.lateness.reset()
            cpu0, wall0, frames0 = os.times(), time.monotonic(), video.frames_encoded
            conn.send("ok")
        elif command == "stats":
            cpu1 = os.times()
            conn.send(
                {
                    "cpu_pct": 100.0
                    * (cpu1.user + cpu1.system - cpu0.user - cpu0.system)
                    / (time.monotonic() - wall0),
                    "loop_p50_ms": 1000.0 * loop.lateness.percentile_s(50),
                    "loop_p99_ms": 1000.0 * loop.lateness.percentile_s(99),
                    "ticks": loop.lateness.ticks,
                    "encoded_fps": (video.frames_encoded - frames0) / (time.monotonic() - wall0),
                }
            )
        elif command == "stop":
            break
    await runner.cleanup()
    await drone.close()


# --- the client side ------------------------------------------------------------------


async def _view(
    session: aiohttp.ClientSession, url: str, stop: asyncio.Event, counts: list[int], slot: int
) -> None:
    """Read the MJPEG stream until `stop`, counting parts into counts[slot]."""
    marker = f"--{BOUNDARY}".encode()
    tail = b""
    async with session.get(url, headers={"Authorization": f"Bearer {TOKEN}"}) as response:
        while not stop.is_set():
            try:
                chunk = await asyncio.wait_for(response.content.readany(), timeout=0.5)
            except TimeoutError:
                continue
            if not chunk:
                break
            data = tail + chunk
            counts[slot] += data.count(marker)
            tail = data[-(len(marker) - 1) :]


def _viewers(
    session: aiohttp.ClientSession, base: str, stop: asyncio.Event, counts: list[int]
) -> list[asyncio.Task[None]]:
    """One `_view` task per slot of `counts`."""
    url = f"{base}/video.mjpg"
    return [asyncio.create_task(_view(session, url, stop, counts, k)) for k in range(len(counts))]


async def _flood(session: aiohttp.ClientSession, base: str, stop: asyncio.Event) -> int:
    """Send stroke messages as fast as the socket takes them; how many were sent."""
    sent = 0
    stroke = {"type": "stroke", "pad": "yaw", "phase": "move", "points": [[0.5, 0.5], [0.6, 0.5]]}
    async with session.ws_connect(f"{base}/ws", headers={"Authorization": f"Bearer {TOKEN}"}) as ws:
        while not stop.is_set() and not ws.closed:
            try:
                await ws.send_json(stroke)
            except ConnectionError:
                break
            sent += 1
            if sent % 100 == 0:
                await asyncio.sleep(0)
    return sent


async def _phase(
    conn: Connection, base: str, viewers: int, seconds: float, flood: bool = False
) -> dict[str, Any]:
    stop = asyncio.Event()
    counts = [0] * viewers
    async with aiohttp.ClientSession() as session:
        tasks = _viewers(session, base, stop, counts)
        flooder = asyncio.create_task(_flood(session, base, stop)) if flood else None
        await asyncio.sleep(1.0)  # connect, and let the first frames flow
        await asyncio.to_thread(conn.send, "reset")
        await asyncio.to_thread(conn.recv)
        before, start = list(counts), time.monotonic()
        await asyncio.sleep(seconds)
        after, elapsed = list(counts), time.monotonic() - start
        await asyncio.to_thread(conn.send, "stats")
        stats: dict[str, Any] = await asyncio.to_thread(conn.recv)
        stop.set()
        await asyncio.gather(*tasks)
        if flooder is not None:
            stats["flood_msgs_per_s"] = await flooder / (elapsed + 1.0)
    stats["fps_per_viewer"] = [(a - b) / elapsed for a, b in zip(after, before, strict=True)]
    return stats


_READ_STAMPS = """async ([durationMs, bits, block]) => {
    const img = document.getElementById("video");
    const canvas = document.createElement("canvas");
    canvas.width = bits * block;
    canvas.height = block;
    const ctx = canvas.getContext("2d", { willReadFrequently: true });
    const samples = [];
    let last = -1;
    const t0 = performance.now();
    const modulus = 2 ** bits;
    return await new Promise((resolve) => {
        function step() {
            if (img.complete && img.naturalWidth > 0) {
                ctx.drawImage(img, 0, 0, bits * block, block, 0, 0, bits * block, block);
                const data = ctx.getImageData(0, 0, bits * block, block).data;
                let value = 0;
                for (let i = 0; i < bits; i++) {
                    const p = ((block >> 1) * bits * block + i * block + (block >> 1)) * 4;
                    value = value * 2 + (data[p] > 127 ? 1 : 0);
                }
                if (value !== last) {
                    last = value;
                    samples.push((Date.now() % modulus) - value);
                }
            }
            if (performance.now() - t0 < durationMs) requestAnimationFrame(step);
            else resolve(samples);
        }
        requestAnimationFrame(step);
    });
}"""


def _glass_to_glass(base: str, seconds: float, chromium: str) -> list[float]:
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium, args=CHROMIUM_FLAGS)
        context = browser.new_context(viewport={"width": 1280, "height": 800}, bypass_csp=True)
        page = context.new_page()
        page.goto(f"{base}/?token={TOKEN}")
        page.wait_for_function("document.getElementById('video').naturalWidth > 0")
        page.wait_for_timeout(1000)
        samples: list[float] = page.evaluate(
            _READ_STAMPS, [seconds * 1000, STAMP_BITS, STAMP_BLOCK_PX]
        )
        browser.close()
    # The first sample may be a frame decoded before the script started.
    return [float(s) for s in samples[1:]]


async def _stop_trials(base: str, trials: int) -> tuple[list[float], list[int]]:
    """Hold a stroke, press Stop, time until a state with the zero command arrives (ms);
    and the sizes of the state messages seen (bytes)."""
    auth = {"Authorization": f"Bearer {TOKEN}"}
    stroke = {"type": "stroke", "pad": "yaw", "points": [[0.5, 0.5], [0.2, 0.5]]}
    delays_ms: list[float] = []
    sizes: list[int] = []
    async with (
        aiohttp.ClientSession() as session,
        session.ws_connect(f"{base}/ws", headers=auth) as ws,
    ):

        async def state_where(test: Any) -> dict[str, Any]:
            while True:
                msg = await asyncio.wait_for(ws.receive(), timeout=10)
                obj: dict[str, Any] = json.loads(msg.data)
                if obj["type"] == "state":
                    sizes.append(len(msg.data))
                    if test(obj):
                        return obj

        for _ in range(trials):
            await state_where(lambda m: not m["stopped"])
            await ws.send_json({**stroke, "phase": "start"})
            await state_where(lambda m: m["command"][3] != 0.0)
            for _ in range(3):
                await asyncio.sleep(0.1)
                await ws.send_json({**stroke, "phase": "move"})
            start = time.perf_counter()
            await ws.send_json({"type": "button", "action": "stop"})
            await state_where(lambda m: m["stopped"] and m["command"] == [0.0, 0.0, 0.0, 0.0])
            delays_ms.append(1000.0 * (time.perf_counter() - start))
            await ws.send_json({**stroke, "phase": "end", "points": []})
            await ws.send_json({"type": "button", "action": "go"})
    return delays_ms, sizes


def _crowd_child(conn: Connection, base: str, clients: int) -> None:
    asyncio.run(_crowd(conn, base, clients))


async def _crowd(conn: Connection, base: str, clients: int) -> None:
    """`clients` idle WebSockets that read everything; reports connect time and traffic."""
    received = [0, 0]  # messages, bytes
    auth = {"Authorization": f"Bearer {TOKEN}"}

    async def idle(ws: aiohttp.ClientWebSocketResponse) -> None:
        async for msg in ws:
            received[0] += 1
            received[1] += len(msg.data)

    async with aiohttp.ClientSession(connector=aiohttp.TCPConnector(limit=0)) as session:
        start = time.perf_counter()
        sockets = await asyncio.gather(
            *(session.ws_connect(f"{base}/ws", headers=auth) for _ in range(clients))
        )
        connect_s = time.perf_counter() - start
        readers = [asyncio.create_task(idle(ws)) for ws in sockets]
        conn.send(connect_s)
        await asyncio.to_thread(conn.recv)  # "reset"
        received[:] = [0, 0]
        start = time.perf_counter()
        await asyncio.to_thread(conn.recv)  # "stats"
        elapsed = time.perf_counter() - start
        conn.send({"msgs_per_s": received[0] / elapsed, "bytes_per_s": received[1] / elapsed})
        for ws in sockets:
            await ws.close()
        await asyncio.gather(*readers, return_exceptions=True)


async def _timed_api_state(base: str, count: int) -> list[float]:
    auth = {"Authorization": f"Bearer {TOKEN}"}
    times_ms = []
    async with aiohttp.ClientSession() as session:
        for _ in range(count):
            start = time.perf_counter()
            async with session.get(f"{base}/api/state", headers=auth) as response:
                await response.read()
            times_ms.append(1000.0 * (time.perf_counter() - start))
            await asyncio.sleep(0.05)
    return times_ms


async def _crowd_phase(
    conn: Connection, base: str, viewers: int, seconds: float, crowd: Connection | None
) -> dict[str, Any]:
    """10 viewers, one client pressing Stop, and (with `crowd`) the crowd's process."""
    stop = asyncio.Event()
    counts = [0] * viewers
    async with aiohttp.ClientSession() as session:
        tasks = _viewers(session, base, stop, counts)
        await asyncio.sleep(1.0)
        for link in (conn, crowd):
            if link is not None:
                await asyncio.to_thread(link.send, "reset")
        await asyncio.to_thread(conn.recv)
        before, start = list(counts), time.perf_counter()
        trials = max(3, int(seconds / 0.8))
        delays_ms, sizes = await _stop_trials(base, trials)
        api_ms = await _timed_api_state(base, 20)
        elapsed = time.perf_counter() - start
        await asyncio.to_thread(conn.send, "stats")
        stats: dict[str, Any] = await asyncio.to_thread(conn.recv)
        if crowd is not None:
            await asyncio.to_thread(crowd.send, "stats")
            stats["crowd"] = await asyncio.to_thread(crowd.recv)
        stop.set()
        await asyncio.gather(*tasks)
    stats.update(stop_ms=delays_ms, state_bytes=statistics.mean(sizes), api_state_ms=api_ms)
    stats["fps_per_viewer"] = [(a - b) / elapsed for a, b in zip(counts, before, strict=True)]
    return stats


def _crowd_report(conn: Connection, base: str, seconds: float, clients: int) -> None:
    alone = asyncio.run(_crowd_phase(conn, base, 10, seconds, None))
    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe()
    process = ctx.Process(target=_crowd_child, args=(child, base, clients), daemon=True)
    process.start()
    connect_s = parent.recv()
    crowded = asyncio.run(_crowd_phase(conn, base, 10, seconds, parent))
    process.join(20)
    print(f"crowd: {clients} WebSocket clients connected in {connect_s:.2f} s")
    print(
        f"{'WebSockets':>10} {'state bytes':>11} {'server CPU %':>12} {'x 1 client':>10} "
        f"{'loop p99 ms':>11} {'/api/state p50..max ms':>22} {'stop->zero p50/max ms':>21}"
    )
    for count, stats in ((1, alone), (clients + 1, crowded)):
        api, stops = stats["api_state_ms"], stats["stop_ms"]
        print(
            f"{count:>10} {stats['state_bytes']:>11.0f} {stats['cpu_pct']:>12.1f} "
            f"{stats['cpu_pct'] / alone['cpu_pct']:>10.2f} {stats['loop_p99_ms']:>11.2f} "
            f"{statistics.median(api):>13.1f}..{max(api):<8.1f} "
            f"{statistics.median(stops):>12.1f}/{max(stops):<8.1f}"
        )
    crowd_traffic = crowded["crowd"]
    print(
        f"the crowd received {crowd_traffic['msgs_per_s']:.0f} messages/s, "
        f"{crowd_traffic['bytes_per_s'] / 1e3:.0f} kB/s in all; fps/viewer with the crowd "
        f"{min(crowded['fps_per_viewer']):.1f}..{max(crowded['fps_per_viewer']):.1f}"
    )


def _percentile(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q / 100 * (len(ordered) - 1)))]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=float, default=6.0, help="length of each phase")
    parser.add_argument("--fps", type=float, default=30.0, help="camera frame rate")
    parser.add_argument("--chromium", default="/usr/bin/chromium", help="Chromium to drive")
    parser.add_argument(
        "--crowd", type=int, default=200, help="idle WebSocket clients in the crowd phase"
    )
    parser.add_argument(
        "--only-crowd", action="store_true", help="run the crowd phase alone (quicker)"
    )
    args = parser.parse_args()

    ctx = mp.get_context("spawn")
    parent, child = ctx.Pipe()
    server = ctx.Process(target=_serve_child, args=(child, args.fps), daemon=True)
    server.start()
    base = f"http://127.0.0.1:{parent.recv()}"
    print(
        f"web bench: {args.fps:g} fps 640x360 camera, {args.seconds:g} s phases, "
        f"{os.cpu_count()} CPUs"
    )
    try:
        _crowd_report(parent, base, args.seconds, args.crowd)
        if args.only_crowd:
            return
        rows = []
        for viewers in (0, 1, 4, 10):
            stats = asyncio.run(_phase(parent, base, viewers, args.seconds))
            rows.append((viewers, stats))
        baseline_cpu = rows[0][1]["cpu_pct"]
        print(
            f"{'viewers':>7} {'encoded fps':>11} {'fps/viewer (min..max)':>22} "
            f"{'server CPU %':>12} {'x baseline':>10} {'loop p50 ms':>11} {'loop p99 ms':>11}"
        )
        for viewers, stats in rows:
            fps = stats["fps_per_viewer"]
            fps_text = f"{min(fps):.1f}..{max(fps):.1f}" if fps else "-"
            ratio = stats["cpu_pct"] / baseline_cpu if baseline_cpu > 0 else float("nan")
            print(
                f"{viewers:>7} {stats['encoded_fps']:>11.1f} {fps_text:>22} "
                f"{stats['cpu_pct']:>12.1f} {ratio:>10.2f} "
                f"{stats['loop_p50_ms']:>11.2f} {stats['loop_p99_ms']:>11.2f}"
            )
        flooded = asyncio.run(_phase(parent, base, 10, args.seconds, flood=True))
        print(
            f"10 viewers and a client flooding (sent {flooded['flood_msgs_per_s']:.0f} messages/s "
            "until the server cut it off): "
            f"fps/viewer {min(flooded['fps_per_viewer']):.1f}, server CPU "
            f"{flooded['cpu_pct']:.1f}%, loop p50 {flooded['loop_p50_ms']:.2f} ms, "
            f"p99 {flooded['loop_p99_ms']:.2f} ms"
        )
        samples = _glass_to_glass(base, args.seconds, args.chromium)
        if samples:
            print(
                f"glass to glass (Chromium, {len(samples)} frames): median "
                f"{statistics.median(samples):.1f} ms, p95 {_percentile(samples, 95):.1f} ms, "
                f"min {min(samples):.1f} ms"
            )
        else:
            print("glass to glass: no frames read back from the page")
    finally:
        parent.send("stop")
        server.join(10)
        if server.is_alive():
            server.terminate()


if __name__ == "__main__":
    main()
