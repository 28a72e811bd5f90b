"""A fleet on one computer: video to the page, stroke-to-drone latency, CPU, against one drone.

N simulated drone nodes (`sketchpilot node --sim-quick`, each its own process) and a
ground station (`sketchpilot serve --fleet`) on loopback; as the baseline, `sketchpilot
serve --sim-quick` with its one drone, run first in the same invocation. For each
drone, a page client (a WebSocket, as the browser's) takes off and then sends a
translate stroke every 100 ms with a new length each time, while an MJPEG viewer
reads its video from the ground station, for --seconds:

- video fps: MJPEG parts the viewer received per second;
- stroke to drone: from sending a stroke message to the moment the node's control
  loop sent the command it makes to the drone (the node's flight log records each
  command change on the same monotonic clock: same computer), p50 and p99;
- CPU: user + system time of each node's process group (the simulator included) and of
  the ground station, as a percentage of one core over the measurement.

Goal: 4 drones at 15 fps each, p99 under 20 ms, no drone more than 1.5x worse than
the baseline's figures.

    python bench/fleet.py [--drones N] [--seconds S]
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import aiohttp

from sketchpilot.log.reader import read_flight_log
from sketchpilot.sketch import Pad, SketchParams, stroke_command

TOKEN = "fleet-bench-token"
HEADERS = {"Authorization": f"Bearer {TOKEN}"}
SPEED_LIMIT = 0.5
# Stroke lengths (pad heights) cycled through, so that each message makes a new command.
LENGTHS = [0.15 + 0.02 * i for i in range(10)]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def start(args: list[str], log: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "sketchpilot", *args],
        stdout=log.open("w"),
        stderr=subprocess.STDOUT,
        env=dict(os.environ, PYTHONUNBUFFERED="1"),
        start_new_session=True,
    )


def stop(proc: subprocess.Popen[bytes]) -> None:
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(30)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)


def group_cpu_s(pgid: int) -> float:
    """User + system CPU seconds of every live process in the process group."""
    total = 0
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[2]) == pgid:  # fields after the name: state ppid pgrp ...
            total += int(fields[11]) + int(fields[12])
    return total / os.sysconf("SC_CLK_TCK")


@dataclass
class DroneFigures:
    name: str
    fps: float
    p50_ms: float
    p99_ms: float
    strokes: int
    cpu_pct: float
    data_dir: Path
    sent: list[tuple[float, float]]


async def wait_ok(
    session: aiohttp.ClientSession, url: str, check: object, timeout_s: float
) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        with contextlib.suppress(aiohttp.ClientError, ValueError):
            async with session.get(url) as response:
                if response.status == 200 and check(await response.json()):  # type: ignore[operator]
                    return
        await asyncio.sleep(0.3)
    raise SystemExit(f"not ready within {timeout_s:g} s: {url}")


async def count_parts(session: aiohttp.ClientSession, url: str, seconds: float) -> float:
    async with session.get(url) as response:
        # Let the stream settle for a second, then count.
        warm_until = time.monotonic() + 1.0
        parts, started = 0, None
        async for chunk in response.content.iter_any():
            now = time.monotonic()
            if now < warm_until:
                continue
            if started is None:
                started = now
            parts += chunk.count(b"--sketchpilotframe")
            if now - started >= seconds:
                return parts / (now - started)
    return 0.0


async def pilot(
    session: aiohttp.ClientSession, ws_url: str, seconds: float, sent: list[tuple[float, float]]
) -> None:
    """Take off, stroke every 100 ms for `seconds`, land; `sent` gets (time, pitch)."""
    async with session.ws_connect(ws_url) as ws:
        airborne = asyncio.Event()

        async def read() -> None:
            async for message in ws:
                data = json.loads(message.data)
                if data.get("type") == "state" and data["drone_state"] in ("hovering", "flying"):
                    airborne.set()

        reader = asyncio.create_task(read())
        await ws.send_json({"type": "button", "action": "takeoff"})
        await asyncio.wait_for(airborne.wait(), 60)
        await asyncio.sleep(1.0)
        end = time.monotonic() + seconds + 1.0
        i = 0
        while time.monotonic() < end:
            length = LENGTHS[i % len(LENGTHS)]
            points = [[0.5, 0.5], [0.5, 0.5 - length]]
            command = stroke_command(
                Pad.TRANSLATE, (0.5, 0.5), (0.5, 0.5 - length), SPEED_LIMIT, SketchParams()
            )
            # Each message starts the stroke afresh: on a loaded machine a refresh that
            # comes after the dead man's 0.3 s finds its stroke closed, and every move
            # after it would be refused.
            phase = "start"
            sent.append((time.monotonic(), command.pitch))
            await ws.send_json(
                {"type": "stroke", "pad": "translate", "phase": phase, "points": points}
            )
            i += 1
            await asyncio.sleep(0.1)
        await ws.send_json(
            {"type": "stroke", "pad": "translate", "phase": "end", "points": [[0.5, 0.5]]}
        )
        await ws.send_json({"type": "button", "action": "land"})
        await asyncio.sleep(0.5)
        reader.cancel()


def latencies_ms(data_dir: Path, sent: list[tuple[float, float]]) -> list[float]:
    commands = []
    for path in sorted((data_dir / "logs").glob("*.mcap")):
        commands += [(c.time_s, c.value.command.pitch) for c in read_flight_log(path).commands]
    commands.sort()
    out = []
    for t_send, pitch in sent:
        match = next((t for t, p in commands if t >= t_send and abs(p - pitch) < 1e-9), None)
        if match is not None and match - t_send < 1.0:
            out.append(1000.0 * (match - t_send))
    return out


def p(values: list[float], q: float) -> float:
    if not values:
        return float("nan")
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, round(q / 100 * (len(ordered) - 1)))]


async def measure(
    base: str, drones: list[tuple[str, str, Path, int]], seconds: float, ground_pgid: int | None
) -> tuple[list[DroneFigures], float | None]:
    """drones: (name, page path prefix, data folder, process group)."""
    async with aiohttp.ClientSession(headers=HEADERS) as session:
        sent: dict[str, list[tuple[float, float]]] = {name: [] for name, *_ in drones}
        pilots = [
            asyncio.create_task(pilot(session, f"{base}{prefix}ws", seconds, sent[name]))
            for name, prefix, _, _ in drones
        ]
        await asyncio.sleep(3.0)  # take-off
        cpu0 = {pgid: group_cpu_s(pgid) for *_, pgid in drones}
        ground0 = group_cpu_s(ground_pgid) if ground_pgid is not None else 0.0
        t0 = time.monotonic()
        fps = await asyncio.gather(
            *(
                count_parts(session, f"{base}{prefix}video.mjpg", seconds)
                for _, prefix, _, _ in drones
            )
        )
        elapsed = time.monotonic() - t0
        cpu = {pgid: 100 * (group_cpu_s(pgid) - cpu0[pgid]) / elapsed for *_, pgid in drones}
        ground = (
            100 * (group_cpu_s(ground_pgid) - ground0) / elapsed
            if ground_pgid is not None
            else None
        )
        await asyncio.gather(*pilots)
    await asyncio.sleep(1.0)
    figures = []
    for (name, _, data_dir, pgid), rate in zip(drones, fps, strict=True):
        nan = float("nan")
        figures.append(DroneFigures(name, rate, nan, nan, 0, cpu[pgid], data_dir, sent[name]))
    return figures, ground


def finish(figures: list[DroneFigures]) -> None:
    """Read the latencies from the flight logs (after the processes closed them)."""
    for f in figures:
        values = latencies_ms(f.data_dir, f.sent)
        f.p50_ms, f.p99_ms = p(values, 50), p(values, 99)
        f.strokes = len(values)


def show(title: str, figures: list[DroneFigures], ground: float | None) -> None:
    print(title)
    print(f"  {'drone':8} {'video fps':>9} {'p50 ms':>7} {'p99 ms':>7} {'strokes':>7} {'CPU %':>6}")
    for f in figures:
        print(
            f"  {f.name:8} {f.fps:9.1f} {f.p50_ms:7.1f} {f.p99_ms:7.1f} "
            f"{f.strokes:7d} {f.cpu_pct:6.0f}"
        )
    if ground is not None:
        print(f"  ground station CPU {ground:.0f}%")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--drones", type=int, default=4)
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="fleet-bench-"))
    print(
        f"{args.drones} drones, {args.seconds:g} s each run, {os.cpu_count()} CPUs; logs in {tmp}"
    )

    port = free_port()
    serve = start(
        [
            "serve",
            "--drone",
            "sim",
            "--sim-quick",
            "--port",
            str(port),
            "--token",
            TOKEN,
            "--data",
            str(tmp / "base"),
        ],
        tmp / "serve.log",
    )
    base_url = f"http://127.0.0.1:{port}"
    try:
        asyncio.run(_ready(f"{base_url}/api/state", lambda s: s.get("drone_state") == "landed"))
        baseline, _ = asyncio.run(
            measure(base_url, [("serve", "/", tmp / "base", serve.pid)], args.seconds, None)
        )
    finally:
        stop(serve)
    finish(baseline)

    web_port, bus_port = free_port(), free_port()
    endpoint = f"tcp/127.0.0.1:{bus_port}"
    ground = start(
        ["serve", "--fleet", "--port", str(web_port), "--token", TOKEN, "--zenoh-listen", endpoint],
        tmp / "ground.log",
    )
    names = [f"drone{i + 1}" for i in range(args.drones)]
    nodes = [
        start(
            [
                "node",
                "--drone",
                "sim",
                "--sim-quick",
                "--name",
                n,
                "--zenoh-connect",
                endpoint,
                "--data",
                str(tmp / n),
            ],
            tmp / f"{n}.log",
        )
        for n in names
    ]
    url = f"http://127.0.0.1:{web_port}"
    try:
        asyncio.run(
            _ready(
                f"{url}/api/fleet",
                lambda f: sorted(d["name"] for d in f["drones"] if d["link"] == "ok") == names,
            )
        )
        drones = [(n, f"/d/{n}/", tmp / n, proc.pid) for n, proc in zip(names, nodes, strict=True)]
        fleet, ground_cpu = asyncio.run(measure(url, drones, args.seconds, ground.pid))
    finally:
        for proc in (*nodes, ground):
            stop(proc)
    finish(fleet)

    show("baseline: serve, one drone", baseline, None)
    show(f"fleet: {args.drones} nodes and a ground station", fleet, ground_cpu)
    b = baseline[0]
    print("ratios against the baseline (1 = as good; goal <= 1.5):")
    worst = 0.0
    for f in fleet:
        ratios = (
            b.fps / f.fps if f.fps else float("inf"),
            f.p99_ms / b.p99_ms,
            f.cpu_pct / b.cpu_pct,
        )
        worst = max(worst, *ratios)
        print(f"  {f.name:8} fps {ratios[0]:.2f}x  p99 {ratios[1]:.2f}x  CPU {ratios[2]:.2f}x")
    # The quick camera makes 15 frames a second: 15 fps is every frame reaching the page
    # (14.5 allows for counting whole frames over a few seconds).
    print(
        f"goal: every drone >= 15 fps: {'yes' if all(f.fps >= 14.5 for f in fleet) else 'no'}; "
        f"p99 < 20 ms: {'yes' if all(f.p99_ms < 20 for f in fleet) else 'no'}; "
        f"worst ratio {worst:.2f}x"
    )
    return 0


async def _ready(url: str, check: object) -> None:
    async with aiohttp.ClientSession(headers=HEADERS) as session:
        await wait_ok(session, url, check, 120)


if __name__ == "__main__":
    sys.exit(main())
