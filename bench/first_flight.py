"""The README's first flight for many seeds: take off from the pad, select the ball,
Collect photos, Orbit, and what the collection holds.

Two parts:

- On the stepped simulator without a browser (`SimFlight`: the same flight stack as the
  page's), for each seed: the orbit as it was before it framed the target (circling at
  the distance the ball was selected from, 4.5 m, no radius limit: the baseline) and the
  orbit now (framing, then circling). Photos, view coverage (`dataset stats`' figure),
  crashes, whether the tracker lost the ball, simulated and wall time.
- `--browser`: the Chromium first flight of tests/browser/test_first_flight.py for the
  same seeds, with its figures: in the open room, past the vase of the obstacle scene
  (the suite's case), and its case of a gust that turns the drone away from the ball
  mid-orbit (seed: the first).
- `--obstacle`: the flights without a browser in the obstacle scene (`serve --sim-scene
  obstacle`: a vase beside the ball hides it for a moment a quarter of the way round):
  the framing orbit with the default tracker and with the simulator's ground-truth box
  as the tracker (the orbit's own part, apart from the tracker's).

All use the quick camera (320 x 180 at 15 fps) with sensor noise, seeded.

    python bench/first_flight.py [--seeds 0,1,2,3] [--browser] [--obstacle]
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from sketchpilot.control.autopilot import AutopilotParams, OrbitPlan
from sketchpilot.control.flight_params import FlightParams
from sketchpilot.control.headless import SimFlight
from sketchpilot.control.modes import Mode
from sketchpilot.control.orbit import OrbitParams
from sketchpilot.dataset.stats import collection_stats
from sketchpilot.dataset.store import read_collection
from sketchpilot.sim.config import CameraParams, SimConfig
from sketchpilot.sim.scenes import Scene, scene_world

ORBIT_LIMIT_S = 150.0


def quick_noisy(seed: int, scene: Scene) -> SimConfig:
    camera = dataclasses.replace(
        CameraParams.load(), width_px=320, height_px=180, fps=15.0, image_noise_std=3.0
    )
    return SimConfig(camera=camera, world=scene_world(scene), seed=seed)


async def fly(
    seed: int, framing: bool, scene: Scene = Scene.LAB, tracker: str = "default"
) -> dict[str, Any]:
    """One first flight; framing False is the baseline (circle where selected)."""
    orbit = OrbitParams() if framing else OrbitParams(max_radius_m=20.0)
    params = FlightParams(autopilot=AutopilotParams(orbit=orbit))
    wall = time.monotonic()
    with tempfile.TemporaryDirectory() as data:
        config = quick_noisy(seed, scene)
        async with SimFlight(
            config, seed=seed, tracker=tracker, flight_params=params, data_dir=Path(data)
        ) as sim:
            await sim.takeoff()
            await sim.wait(2.0)
            sim.select("ball")
            await sim.wait(0.5)
            sim.flight.start_collection("ball", "soccer ball")
            sim.flight.start_orbit(OrbitPlan(frame=framing), sim.now_s())
            start_s, lost, searches = sim.now_s(), False, 0
            while sim.now_s() - start_s < ORBIT_LIMIT_S and not sim.crashes:
                await sim.wait(0.25)
                mode = sim.flight.mode_state.mode
                searches += mode is Mode.LOST and not lost
                lost = mode is Mode.LOST
                if mode in (Mode.TRACKING, Mode.MANUAL):
                    break
            orbit_s = sim.now_s() - start_s
            await sim.flight.flush()
            sim.flight.stop_collection()
            stats = collection_stats(read_collection(Path(data) / "ball").samples)
            return {
                "seed": seed,
                "orbit": ("framing" if framing else "baseline")
                + ("" if scene is Scene.LAB else f", {scene.value}, {tracker} tracker"),
                "photos": stats.images,
                "coverage": round(stats.coverage, 3),
                "crashes": sim.crashes,
                "searches": searches,
                "end": sim.flight.mode_state.mode.name,
                "orbit_sim_s": round(orbit_s, 1),
                "wall_s": round(time.monotonic() - wall, 1),
            }


def browser(seeds: list[int]) -> list[dict[str, Any]]:
    """The Chromium test for these seeds; its figures, one dict per run."""
    with tempfile.TemporaryDirectory() as scratch:
        figures = Path(scratch) / "figures.jsonl"
        env = dict(os.environ)
        env["SKETCHPILOT_FIRST_FLIGHT_SEEDS"] = ",".join(map(str, seeds))
        env["SKETCHPILOT_FIRST_FLIGHT_FIGURES"] = str(figures)
        env["SKETCHPILOT_FIRST_FLIGHT_OPEN"] = "1"
        test = Path(__file__).parent.parent / "tests" / "browser" / "test_first_flight.py"
        command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(test)]
        subprocess.run(command, env=env, check=False)
        if not figures.exists():
            return []
        return [json.loads(line) for line in figures.read_text().splitlines()]


def table(rows: list[dict[str, Any]], keys: list[str]) -> None:
    def cell(value: Any) -> str:
        return f"{value:.3f}" if isinstance(value, float) else str(value)

    widths = [max(12, len(k), *(len(cell(r.get(k))) for r in rows)) for k in keys]
    print(" ".join(f"{k:>{w}}" for k, w in zip(keys, widths, strict=True)))
    for row in rows:
        print(" ".join(f"{cell(row.get(k)):>{w}}" for k, w in zip(keys, widths, strict=True)))


def summary(rows: list[dict[str, Any]], kind: str) -> None:
    """For each kind of run: how many seeds met the issue's bar."""
    for name in sorted({row[kind] for row in rows}):
        mine = [r for r in rows if r[kind] == name]
        good = sum(r["photos"] >= 30 and r["coverage"] >= 0.9 and not r["crashes"] for r in mine)
        print(f"{name}: {good} of {len(mine)} seeds with >= 30 photos, coverage >= 0.9, no crash")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0,1,2,3", help="comma-separated (default 0,1,2,3)")
    parser.add_argument("--browser", action="store_true", help="also the Chromium first flight")
    parser.add_argument(
        "--obstacle",
        action="store_true",
        help="also, without a browser, past a vase that hides the ball",
    )
    args = parser.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    rows = [asyncio.run(fly(seed, framing)) for seed in seeds for framing in (False, True)]
    if args.obstacle:
        rows += [
            asyncio.run(fly(seed, True, Scene.OBSTACLE, tracker))
            for seed in seeds
            for tracker in ("default", "truth")
        ]
    keys = ["seed", "orbit", "photos", "coverage", "crashes", "searches", "end", "orbit_sim_s"]
    table(rows, [*keys, "wall_s"])
    summary(rows, "orbit")
    if args.browser:
        print("\nChromium first flight (tests/browser/test_first_flight.py):")
        keys = ["case", "seed", "photos", "coverage", "crashes", "end_mode", "searched"]
        keys += ["orbit_sim_s", "orbit_wall_s", "missing_deg"]
        runs = browser(seeds)
        table(runs, keys)
        summary(runs, "case")


if __name__ == "__main__":
    main()
