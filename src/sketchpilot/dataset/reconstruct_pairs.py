"""Checking matched photo pairs against where the drone says the camera was.

Measured on the simulator's 60-photo orbit of the ball: COLMAP's geometric verification
keeps 1224 image pairs, and 621 of them are not the geometry of the two camera poses the
drone flew (most of their matches land more than 4 px from the epipolar lines that the
poses imply). They are real-looking matches between photos taken far apart: the room's
tiled floor and wall textures repeat, so one stretch of floor matches another by a
homography. Those pairs fold the loop (0.7-2 m errors in whole arcs of it), and pose
priors in the bundle adjustment do not undo them. Dropping them before mapping gives a
model whose camera centres are within millimetres of the truth.

The check: from the drone's camera poses, the pair's fundamental matrix
F = K^-T [t]x R K^-1 (Hartley and Zisserman, eq. 9.12), and each verified match's
Sampson distance to it (eq. 11.9). A pair keeps only its matches within the threshold,
and is dropped when fewer than half of its matches, or fewer than `min_matches`, pass.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .reconstruct_align import Array, body_rotation

# The OpenCV/COLMAP camera axes (x right, y down, z forward) in the body FLU frame of a
# camera looking straight ahead: the columns are -y_body, -z_body, +x_body.
BODY_FROM_CV_CAMERA: Array = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


@dataclass(frozen=True, slots=True)
class CameraPose:
    """A camera's pose from the drone: world-from-camera rotation (3, 3) in OpenCV axes,
    and its centre (3,) in metres."""

    rotation: Array
    center_m: Array


def camera_pose(attitude_rad: Array, center_m: Array) -> CameraPose:
    """The camera's pose from the drone's (roll, pitch, yaw) and the camera's centre."""
    r = body_rotation(float(attitude_rad[0]), float(attitude_rad[1]), float(attitude_rad[2]))
    return CameraPose(r @ BODY_FROM_CV_CAMERA, np.asarray(center_m, dtype=np.float64))


def fundamental_from_poses(k: Array, pose1: CameraPose, pose2: CameraPose) -> Array:
    """The fundamental matrix (3, 3) with x2^T F x1 = 0 for pixels of camera 1 and 2
    (pinhole calibration matrix k (3, 3) shared by both)."""
    r21 = pose2.rotation.T @ pose1.rotation
    t21 = pose2.rotation.T @ (pose1.center_m - pose2.center_m)
    tx = np.array([[0.0, -t21[2], t21[1]], [t21[2], 0.0, -t21[0]], [-t21[1], t21[0], 0.0]])
    k_inv = np.linalg.inv(k)
    f: Array = k_inv.T @ tx @ r21 @ k_inv
    return f


def sampson_px(f: Array, pts1_px: Array, pts2_px: Array) -> Array:
    """The Sampson distance (N,) in pixels of matched points (N, 2) and (N, 2) to F."""
    x1 = np.c_[pts1_px, np.ones(len(pts1_px))]
    x2 = np.c_[pts2_px, np.ones(len(pts2_px))]
    fx1 = x1 @ f.T
    ftx2 = x2 @ f
    num = np.sum(x2 * fx1, axis=1) ** 2
    den = fx1[:, 0] ** 2 + fx1[:, 1] ** 2 + ftx2[:, 0] ** 2 + ftx2[:, 1] ** 2
    out: Array = np.sqrt(num / np.maximum(den, 1e-30))
    return out


def consistent_matches(
    f: Array,
    pts1_px: Array,
    pts2_px: Array,
    *,
    threshold_px: float,
    min_matches: int,
) -> npt.NDArray[np.bool_] | None:
    """Which matches agree with F (a mask (N,)), or None when the pair should be dropped:
    fewer than half of them, or fewer than min_matches, are within threshold_px."""
    if len(pts1_px) == 0:
        return None
    ok: npt.NDArray[np.bool_] = sampson_px(f, pts1_px, pts2_px) <= threshold_px
    passed = int(ok.sum())
    if passed < min_matches or passed < 0.5 * len(ok):
        return None
    return ok
