from __future__ import annotations

import math

import numpy as np
import pytest
from dataset_fakes import telemetry
from hypothesis import given, settings
from hypothesis import strategies as st

from sketchpilot.dataset.reconstruct_align import (
    PositionSource,
    Similarity,
    body_rotation,
    camera_positions_m,
    drone_positions,
    fit_similarity_ransac,
    rms_m,
    umeyama,
)
from sketchpilot.dataset.sample import DatasetSample
from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.geometry import BoxPx, Pose


def _rotation(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    axis = axis / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle_rad) * k + (1 - math.cos(angle_rad)) * k @ k


@settings(max_examples=40, deadline=None)
@given(
    scale=st.floats(0.05, 20.0),
    angle=st.floats(-3.1, 3.1),
    seed=st.integers(0, 10_000),
)
def test_umeyama_recovers_a_known_similarity(scale: float, angle: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    truth = Similarity(scale, _rotation(rng.normal(size=3), angle), rng.normal(size=3) * 5)
    src = rng.normal(size=(12, 3))
    found = umeyama(src, truth.apply(src))
    assert found.scale == pytest.approx(scale, rel=1e-6)
    assert np.allclose(found.rotation, truth.rotation, atol=1e-6)
    assert np.allclose(found.apply(src), truth.apply(src), atol=1e-6 * max(1.0, scale))


def test_umeyama_refuses_points_that_coincide() -> None:
    with pytest.raises(ValueError, match="coincide"):
        umeyama(np.ones((5, 3)), np.zeros((5, 3)))
    with pytest.raises(ValueError, match="at least 3"):
        umeyama(np.zeros((2, 3)), np.zeros((2, 3)))


def test_ransac_fit_ignores_a_folded_arc_of_cameras() -> None:
    rng = np.random.default_rng(1)
    angles = np.linspace(0, 2 * math.pi, 40, endpoint=False)
    world = np.c_[1.4 * np.cos(angles), 1.4 * np.sin(angles), np.full(40, 1.1)]
    truth = Similarity(0.3, _rotation(np.array([1.0, 2, 3]), 0.7), np.array([4.0, -1, 2]))
    model = (world - truth.translation) @ truth.rotation / truth.scale  # world = T(model)
    model[10:18] += np.array([2.0, -1.0, 0.5])  # an arc placed wrongly, in model units
    model += rng.normal(scale=0.001, size=model.shape)
    fit = fit_similarity_ransac(model, world, rng, inlier_threshold_m=0.1)
    assert fit.inliers.sum() == 32 and not fit.inliers[10:18].any()
    assert fit.inlier_rms_m < 0.01
    assert fit.all_rms_m > 0.25  # the folded arc (0.69 m off) is still reported
    assert fit.transform.scale == pytest.approx(0.3, rel=0.01)
    plain = umeyama(model, world)
    assert rms_m(plain.apply(model)[:10], world[:10]) > 0.05  # a plain fit is pulled off


def test_body_rotation_turns_forward_into_the_heading() -> None:
    forward = body_rotation(0.0, 0.0, math.pi / 2) @ np.array([1.0, 0, 0])
    assert np.allclose(forward, [0, 1, 0])
    # REP-103: a positive pitch puts the nose down.
    nose = body_rotation(0.0, 0.2, 0.0) @ np.array([1.0, 0, 0])
    assert nose[2] < 0


def _sample(index: int, time_s: float, **kw: object) -> DatasetSample:
    return DatasetSample(
        index=index,
        width_px=64,
        height_px=48,
        box_px=BoxPx(1, 1, 10, 10),
        psr=20.0,
        capture_time_s=time_s,
        frame_id=index,
        label="ball",
        **kw,  # type: ignore[arg-type]
    )


def test_camera_positions_add_the_mount_offset_turned_by_the_heading() -> None:
    samples = [
        _sample(1, 0.0, truth_pose=Pose(1.0, 2.0, 1.0, math.pi / 2)),
        _sample(2, 1.0, truth_pose=Pose(1.0, 2.0, 1.0, math.pi)),
    ]
    drone = drone_positions(samples)
    assert drone is not None and drone.source == PositionSource.TRUTH
    centers = camera_positions_m(drone, (0.26, 0.0, 0.05))
    assert np.allclose(centers, [[1.0, 2.26, 1.05], [0.74, 2.0, 1.05]])


def test_drone_positions_are_dead_reckoned_from_telemetry_without_truth() -> None:
    # Flying a circle of radius 1 m at 0.5 rad/s facing its centre: sideways at 0.5 m/s.
    samples = []
    for i in range(64):
        t = 0.1 * i
        azimuth = 0.5 * t
        tele = Telemetry(
            time_s=t, state=DroneState.FLYING, battery_pct=80, altitude_m=1.2,
            yaw_rad=azimuth + math.pi, vy_m_s=-0.5,
        )  # fmt: skip
        samples.append(_sample(i + 1, t, telemetry=tele))
    drone = drone_positions(samples)
    assert drone is not None and drone.source == PositionSource.TELEMETRY
    truth = np.array([[math.cos(0.05 * i) - 1, math.sin(0.05 * i), 1.2] for i in range(64)])
    assert rms_m(drone.position_m, truth) < 0.01


def test_drone_positions_are_none_without_telemetry_or_truth() -> None:
    samples = [_sample(1, 0.0, telemetry=telemetry(0.0)), _sample(2, 1.0)]
    assert drone_positions(samples) is None
    assert drone_positions([]) is None
