from __future__ import annotations

import json
from pathlib import Path

import pytest

from sketchpilot.dataset.camera import (
    CAMERA_FILE,
    camera_from_json,
    camera_to_json,
    read_camera,
    write_camera,
)
from sketchpilot.dataset.collector import DatasetCollector
from sketchpilot.drone.api import CameraInfo
from sketchpilot.errors import CollectionError


def test_a_camera_round_trips_through_camera_json(tmp_path: Path) -> None:
    camera = CameraInfo(640, 360, 80.0, 30.0, (0.26, 0.0, 0.01))
    write_camera(tmp_path, camera)
    assert read_camera(tmp_path) == camera
    value = json.loads((tmp_path / CAMERA_FILE).read_text())
    assert value["focal_px"] == pytest.approx(camera.focal_px)


def test_a_collection_without_camera_json_has_no_camera(tmp_path: Path) -> None:
    assert read_camera(tmp_path) is None


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"version": 9}, "version"),
        ({"width_px": 0}, "size"),
        ({"hfov_deg": 0.5}, "hfov"),
        ({"mount_m": [0, 0]}, "mount_m"),
        ({"mount_m": [0, 0, "x"]}, "mount_m"),
    ],
)
def test_a_bad_camera_file_is_named(change: dict[str, object], message: str) -> None:
    value = json.loads(camera_to_json(CameraInfo(64, 48, 60.0, 30.0)))
    value.update(change)
    with pytest.raises(ValueError, match=message):
        camera_from_json(json.dumps(value))


def test_reading_a_broken_camera_file_raises_a_collection_error(tmp_path: Path) -> None:
    (tmp_path / CAMERA_FILE).write_text("{not json")
    with pytest.raises(CollectionError, match=r"camera\.json is not a valid camera file"):
        read_camera(tmp_path)


def test_a_collection_started_with_the_drones_camera_saves_it(tmp_path: Path) -> None:
    collector = DatasetCollector(tmp_path)
    camera = CameraInfo(640, 360, 80.0, 30.0, (0.26, 0.0, 0.0))
    collector.start("with-camera", "ball", camera)
    collector.stop()
    assert read_camera(tmp_path / "with-camera") == camera
    collector.start("without", "ball")
    collector.stop()
    assert read_camera(tmp_path / "without") is None
