"""ORBIT on the real simulator: once round the ball, collecting as it goes.

The flight is judged twice: with the simulator's ground-truth box as the "tracker"
(the orbit and the collection alone), and with the real default tracker. And once past
a vase that hides the ball for a moment (the obstacle scene), with the ground truth.
"""

from __future__ import annotations

import asyncio
import dataclasses
from pathlib import Path

import pytest

from sketchpilot.control.autopilot import OrbitDirection, OrbitPlan
from sketchpilot.control.collect import CollectPlan, CollectReport, collect
from sketchpilot.control.headless import SimFlight
from sketchpilot.control.modes import Mode
from sketchpilot.dataset.collector import CollectorParams
from sketchpilot.dataset.stats import collection_stats
from sketchpilot.dataset.store import read_collection
from sketchpilot.events import FlightNotice
from sketchpilot.geometry import Pose
from sketchpilot.sim.config import CameraParams, SimConfig
from sketchpilot.sim.scenes import obstacle_world

pytestmark = pytest.mark.slow


def quick_camera() -> CameraParams:
    """`study run --quick`'s camera: 320 x 180 at 15 fps."""
    return dataclasses.replace(CameraParams.load(), width_px=320, height_px=180, fps=15.0)


def orbit_once(tmp_path: Path, tracker: str, camera: CameraParams | None = None) -> CollectReport:
    plan = CollectPlan(
        target="ball",
        name="ball",
        label="soccer ball",
        seconds=60.0,
        orbit=True,
        speed_deg_s=16.0,
        direction=OrbitDirection.RIGHT,
        radius_m=1.0,
        angle_deg=360.0,
    )

    async def fly() -> CollectReport:
        # Two images a second at 16 degrees a second: one image every 8 degrees, as one a
        # second at 8 degrees a second would give, in half the time.
        rate = CollectorParams(rate_hz=2.0)
        # Start hovering 1.2 m in front of the ball (west of it, facing it).
        start = Pose(1.3, 0.6, 1.1, 0.0)
        config = SimConfig(start_pose=start)
        if camera is not None:
            config = dataclasses.replace(config, camera=camera)
        async with SimFlight(
            config, tracker=tracker, data_dir=tmp_path, collector_params=rate
        ) as sim:
            report = await collect(sim, plan)
            # It went round the ball, not just round itself.
            assert report.flown_s < 30.0
            return report

    return asyncio.run(fly())


def check(report: CollectReport) -> None:
    assert report.crashes == 0
    assert report.images >= 30
    assert report.coverage >= 0.9
    collection = read_collection(report.directory)
    assert len(collection.samples) == report.images
    assert (report.directory / "annotations.json").is_file()


def test_an_orbit_of_360_degrees_collects_30_images_covering_90_percent_of_views(
    tmp_path: Path,
) -> None:
    # The quick camera: the orbit's own part renders a quarter of the pixels (the
    # default tracker, below, is judged at the full size, where it holds all round).
    check(orbit_once(tmp_path, "truth", quick_camera()))


def test_an_orbit_with_the_default_tracker_also_goes_all_the_way_round(tmp_path: Path) -> None:
    check(orbit_once(tmp_path, "default"))


def test_an_orbit_past_a_vase_that_hides_the_ball_searches_finds_it_again_and_goes_round(
    tmp_path: Path,
) -> None:
    # The orbit's own part of the ball going behind something: with the ground-truth
    # "tracker" (lost exactly while the ball is fully hidden) in the obstacle scene.
    # Hovering 1.2 m west of the ball, facing it: the vase is a quarter of the way round.
    config = SimConfig(
        camera=quick_camera(), world=obstacle_world(), start_pose=Pose(1.3, 0.6, 1.1, 0.0)
    )

    async def fly() -> tuple[int, list[Mode], list[str]]:
        # Three photos a second at 16 degrees a second: no 10-degree side is skipped by
        # the sampling, only the ones behind the vase (the orbit twice as fast as the
        # first flight's, to keep the suite short).
        rate = CollectorParams(rate_hz=3.0)
        async with SimFlight(
            config, tracker="truth", data_dir=tmp_path, collector_params=rate
        ) as sim:
            said: list[str] = []

            def hear(event: object) -> None:
                if isinstance(event, FlightNotice):
                    said.append(event.text)

            sim.station.bus.subscribe(hear)
            await sim.takeoff()
            sim.select("ball")
            await sim.wait(0.5)
            sim.flight.start_collection("ball", "soccer ball")
            sim.flight.start_orbit(OrbitPlan(speed_deg_s=16.0), sim.now_s())
            modes = []
            start_s = sim.now_s()
            while sim.now_s() - start_s < 90.0 and not sim.crashes:
                await sim.wait(0.25)
                modes.append(sim.flight.mode)
                if sim.flight.mode in (Mode.TRACKING, Mode.MANUAL):
                    break
            await sim.flight.flush()
            sim.flight.stop_collection()
            return sim.crashes, modes, said

    crashes, modes, said = asyncio.run(fly())
    assert crashes == 0
    assert Mode.LOST in modes, "the vase never hid the ball: the test proves nothing"
    assert modes[-1] is Mode.TRACKING, "\n".join(said)
    assert any("Found the target again" in text for text in said), said
    stats = collection_stats(read_collection(tmp_path / "ball").samples)
    assert stats.images >= 30
    assert stats.coverage >= 0.9, "\n".join(said)
