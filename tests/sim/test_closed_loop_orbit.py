"""ORBIT on the real simulator: once round the ball, collecting as it goes.

The flight is judged twice: with the simulator's ground-truth box as the "tracker"
(the orbit and the collection alone), and with the real default tracker.
"""

from __future__ import annotations

import asyncio
from pathlib import Path

import pytest

from sketchpilot.control.autopilot import OrbitDirection
from sketchpilot.control.collect import CollectPlan, CollectReport, collect
from sketchpilot.control.headless import SimFlight
from sketchpilot.dataset.collector import CollectorParams
from sketchpilot.dataset.store import read_collection
from sketchpilot.geometry import Pose
from sketchpilot.sim.config import SimConfig

pytestmark = pytest.mark.slow


def orbit_once(tmp_path: Path, tracker: str) -> CollectReport:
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
        config = SimConfig(start_pose=Pose(1.3, 0.6, 1.1, 0.0))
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
    check(orbit_once(tmp_path, "truth"))


def test_an_orbit_with_the_default_tracker_also_goes_all_the_way_round(tmp_path: Path) -> None:
    check(orbit_once(tmp_path, "default"))
