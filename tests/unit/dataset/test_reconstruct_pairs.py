from __future__ import annotations

import math

import numpy as np

from sketchpilot.dataset.reconstruct_pairs import (
    camera_pose,
    consistent_matches,
    fundamental_from_poses,
    sampson_px,
)

K = np.array([[380.0, 0, 320], [0, 380.0, 180], [0, 0, 1]])


def _project(pose_rotation: np.ndarray, center: np.ndarray, points: np.ndarray) -> np.ndarray:
    cam = (points - center) @ pose_rotation  # world -> OpenCV camera
    px = cam @ K.T
    return px[:, :2] / px[:, 2:3]


def _two_views() -> tuple[np.ndarray, np.ndarray, object, object]:
    rng = np.random.default_rng(3)
    points = rng.uniform([-0.5, -0.5, 0.5], [0.5, 0.5, 1.5], size=(60, 3))
    pose1 = camera_pose(np.array([0.0, 0.0, math.pi]), np.array([1.5, 0.0, 1.0]))
    pose2 = camera_pose(np.array([0.0, 0.0, math.pi + 0.3]), np.array([1.43, 0.44, 1.0]))
    return (
        _project(pose1.rotation, pose1.center_m, points),
        _project(pose2.rotation, pose2.center_m, points),
        pose1,
        pose2,
    )


def test_matches_of_the_true_poses_lie_on_their_epipolar_lines() -> None:
    pts1, pts2, pose1, pose2 = _two_views()
    f = fundamental_from_poses(K, pose1, pose2)  # type: ignore[arg-type]
    assert sampson_px(f, pts1, pts2).max() < 1e-6
    keep = consistent_matches(f, pts1, pts2, threshold_px=2.0, min_matches=15)
    assert keep is not None and keep.all()


def test_a_pair_matched_across_a_repeated_texture_is_dropped() -> None:
    pts1, pts2, pose1, pose2 = _two_views()
    f = fundamental_from_poses(K, pose1, pose2)  # type: ignore[arg-type]
    shifted = pts2 + np.array([60.0, 25.0])  # the same pattern one tile over
    assert consistent_matches(f, pts1, shifted, threshold_px=4.0, min_matches=15) is None


def test_a_few_wrong_matches_are_trimmed_and_the_pair_kept() -> None:
    pts1, pts2, pose1, pose2 = _two_views()
    f = fundamental_from_poses(K, pose1, pose2)  # type: ignore[arg-type]
    bad = pts2.copy()
    bad[:10] += 40.0
    keep = consistent_matches(f, pts1, bad, threshold_px=4.0, min_matches=15)
    assert keep is not None and not keep[:10].any() and keep[10:].all()
    assert consistent_matches(f, pts1[:10], pts2[:10], threshold_px=4, min_matches=15) is None
