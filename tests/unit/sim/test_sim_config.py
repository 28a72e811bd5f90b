"""SimConfig and the airframe/camera parameter files."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest

from sketchpilot.geometry import Pose
from sketchpilot.sim.config import AirframeParams, CameraParams, SimConfig


def test_defaults_are_the_ardrone_indoor_limits_and_the_issue_camera() -> None:
    cfg = SimConfig()
    assert cfg.airframe.max_tilt_deg == 12.0
    assert cfg.airframe.max_vz_m_s == 0.7
    assert cfg.airframe.max_yaw_rate_deg_s == 100.0
    assert cfg.airframe.battery_life_s == 12 * 60
    assert (cfg.camera.width_px, cfg.camera.height_px, cfg.camera.fps) == (640, 360, 30.0)
    assert 75 <= cfg.camera.hfov_deg <= 85
    assert cfg.physics_rate_hz >= 200


def test_drag_makes_full_tilt_balance_at_the_configured_maximum_speed() -> None:
    air = AirframeParams.load()
    thrust_acc = 9.81 * math.tan(math.radians(air.max_tilt_deg))
    assert thrust_acc / air.drag_per_s == pytest.approx(air.max_speed_m_s)


def test_a_physics_rate_below_200_hz_is_rejected() -> None:
    with pytest.raises(ValueError, match="physics_rate_hz"):
        SimConfig(physics_rate_hz=100.0)


@pytest.mark.parametrize(
    ("field", "value"),
    [("max_tilt_deg", -1.0), ("max_vz_m_s", math.nan), ("battery_life_s", 0.0),
     ("max_tilt_deg", 60.0), ("mass_kg", "heavy"), ("landing_vz_m_s", 5.0)],
)  # fmt: skip
def test_bad_airframe_values_are_rejected_with_their_name(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(AirframeParams.load(), **{field: value})


@pytest.mark.parametrize(
    ("field", "value"),
    [("width_px", 0), ("height_px", 640.5), ("fps", -30.0), ("hfov_deg", 179.0),
     ("image_noise_std", -1.0)],
)  # fmt: skip
def test_bad_camera_values_are_rejected_with_their_name(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(CameraParams.load(), **{field: value})


def test_a_camera_file_with_an_unknown_key_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "cam.toml"
    text = (Path(__file__).parents[3] / "src/sketchpilot/sim/params/camera.toml").read_text()
    path.write_text(text + "\nzoom = 2\n")
    with pytest.raises(ValueError, match="unknown CameraParams keys"):
        CameraParams.load(path)


def test_a_camera_file_with_a_missing_key_or_bad_toml_is_rejected(tmp_path: Path) -> None:
    path = tmp_path / "cam.toml"
    path.write_text("width_px = 320\n")
    with pytest.raises(ValueError, match="missing CameraParams keys"):
        CameraParams.load(path)
    path.write_text("width_px = = 320\n")
    with pytest.raises(ValueError, match="not valid TOML"):
        CameraParams.load(path)
    with pytest.raises(ValueError, match="cannot read"):
        CameraParams.load(tmp_path / "absent.toml")


def test_a_start_pose_outside_the_room_is_rejected() -> None:
    with pytest.raises(ValueError, match="outside the room"):
        SimConfig(start_pose=Pose(9.0, 0.0, 1.0, 0.0))
    with pytest.raises(ValueError, match="finite"):
        SimConfig(start_pose=Pose(0.0, math.inf, 1.0, 0.0))
