from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from sketchpilot.sim.config import CameraParams
from sketchpilot.sim.world import default_world
from sketchpilot.studies.study import Target, TargetKind, load_study
from sketchpilot.studies.viewpoints import separation_m, vertical_fov_rad, viewpoints


def _vfov() -> float:
    camera = CameraParams.load()
    return vertical_fov_rad(camera.hfov_deg, camera.width_px, camera.height_px)


def test_study2s_two_targets_need_viewpoints_at_least_1_5_m_apart() -> None:
    study = load_study("study2")
    alarm, ball = (t for t in study.targets if t.kind is TargetKind.FACE)
    world = default_world()
    a = viewpoints(alarm, world, _vfov())
    b = viewpoints(ball, world, _vfov())
    assert len(a) > 100 and len(b) > 100
    assert separation_m(a, b) >= 1.5


def test_without_approach_sides_one_spot_faces_both_targets() -> None:
    # What study2 was before it set a side per target: the check has teeth.
    study = load_study("study2")
    loose = [
        dataclasses.replace(t, approach_deg=None, distance_tolerance_m=0.5)
        for t in study.targets
        if t.kind is TargetKind.FACE
    ]
    world = default_world()
    a, b = (viewpoints(t, world, _vfov()) for t in loose)
    assert separation_m(a, b) < 1.0


def test_viewpoints_respect_distance_side_and_elevation() -> None:
    world = default_world()
    target = Target(
        TargetKind.FACE, "fire_alarm", distance_tolerance_m=0.2, approach_deg=180.0,
        approach_tolerance_deg=20.0,
    )  # fmt: skip
    points = viewpoints(target, world, _vfov())
    centre = np.array(world.object("fire_alarm").center_m)
    offset = points - centre
    distance = np.linalg.norm(offset, axis=1)
    assert np.all(np.abs(distance - 1.0) <= 0.2 + 1e-9)
    assert np.all(offset[:, 0] < 0)  # west of the east wall's alarm
    around = np.degrees(np.arctan2(offset[:, 1], offset[:, 0]))
    assert np.all(np.abs((around - 180.0 + 180.0) % 360.0 - 180.0) <= 20.0 + 1e-9)
    elevation = np.degrees(np.arctan2(np.abs(offset[:, 2]), np.hypot(offset[:, 0], offset[:, 1])))
    assert np.all(elevation <= math.degrees(math.atan(0.3 * math.tan(_vfov() / 2))) + 1e-9)


def test_an_impossible_target_says_so() -> None:
    world = default_world()
    far = Target(TargetKind.FACE, "fire_alarm", distance_m=20.0, distance_tolerance_m=0.1)
    with pytest.raises(ValueError, match="cannot be reached"):
        separation_m(viewpoints(far, world, _vfov()), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="only 'face'"):
        viewpoints(Target(TargetKind.RETURN), world, _vfov())
