from __future__ import annotations

import math
from pathlib import Path

import pytest
from dataset_fakes import fill_collection, telemetry

from sketchpilot.dataset.sample import DatasetSample
from sketchpilot.dataset.stats import azimuth_bin, collection_stats, view_coverage
from sketchpilot.dataset.store import read_collection
from sketchpilot.geometry import BoxPx, Pose


def test_azimuth_bins_are_ten_degrees_counter_clockwise_from_zero() -> None:
    assert azimuth_bin(0.0) == 0
    assert azimuth_bin(math.radians(9.99)) == 0
    assert azimuth_bin(math.radians(10.01)) == 1
    assert azimuth_bin(math.radians(-5)) == 35
    assert azimuth_bin(math.radians(359.999)) == 35
    assert azimuth_bin(2 * math.pi) == 0
    with pytest.raises(ValueError, match="finite"):
        azimuth_bin(math.inf)


def test_view_coverage_counts_distinct_bins() -> None:
    assert view_coverage([]) == 0.0
    assert view_coverage([0.01, 0.02, 0.03]) == pytest.approx(1 / 36)
    assert view_coverage(math.radians(5 + 10 * i) for i in range(36)) == 1.0
    half = [math.radians(5 + 10 * i) for i in range(18)]
    assert view_coverage(half) == pytest.approx(0.5)


def test_stats_of_a_full_orbit_cover_every_bin(tmp_path: Path) -> None:
    fill_collection(tmp_path, "orbit", 72)
    stats = collection_stats(read_collection(tmp_path / "orbit").samples)
    assert stats.images == 72
    assert stats.coverage == 1.0 and stats.covered_bins == 36
    assert stats.coverage_source == "ground truth"
    assert stats.mean_psr == pytest.approx(sum(10.0 + i for i in range(72)) / 72)


def sample(index: int, **kwargs: object) -> DatasetSample:
    return DatasetSample(
        index=index,
        width_px=100,
        height_px=100,
        box_px=BoxPx(10, 10, 20, 20),
        psr=10.0,
        capture_time_s=float(index),
        frame_id=index,
        label="ball",
        **kwargs,  # type: ignore[arg-type]
    )


def test_views_come_from_ground_truth_first_and_from_the_heading_otherwise() -> None:
    # The drone faces the target: heading 180 degrees means it stands at azimuth 0.
    by_heading = sample(1, telemetry=telemetry(0.0, yaw_rad=math.pi))
    assert by_heading.view_azimuth_rad == pytest.approx(0.0, abs=1e-9)
    truth = sample(
        2,
        telemetry=telemetry(0.0, yaw_rad=0.0),
        truth_pose=Pose(0, 0, 1, 0.3),
        target_bearing_rad=math.radians(-90),
    )
    assert truth.view_azimuth_rad == pytest.approx(math.radians(90))
    assert sample(3).view_azimuth_rad is None
    assert collection_stats([by_heading]).coverage_source == "heading"
    assert collection_stats([by_heading, truth]).coverage_source == "mixed"
    empty = collection_stats([sample(3)])
    assert empty.coverage == 0.0 and empty.coverage_source == "none"
    assert collection_stats([]).mean_psr is None
