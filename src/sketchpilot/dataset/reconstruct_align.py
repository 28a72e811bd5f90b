"""Metric scale for a reconstruction: where the camera was, and a robust similarity fit.

Structure from motion finds camera poses up to an unknown similarity (scale, rotation,
translation). The drone knows where it was, so the model is put into the drone's world
frame (metres, z up; see `sketchpilot.geometry`) by the similarity that best maps the
model's camera centres onto the camera positions the drone reports:

- `camera_positions_m`: where the camera's optical centre was for each photo. The drone's
  pose is the pose of its centre; the camera sits `mount_m` away from it in the body FLU
  frame (about 0.26 m forward on the simulated AR.Drone), so the mount offset is rotated
  by the drone's attitude (roll, pitch and yaw) and added. Without a known offset the
  camera is taken to be at the drone's centre.
- The drone's positions come from the simulator's ground truth where a sample has it,
  else from dead reckoning: the telemetry's body velocities rotated by the heading and
  integrated from photo to photo (trapezoids), with the telemetry's altitude, as the
  flight report does for its path (`sketchpilot.log.report.flight_path`). It drifts.
- `fit_similarity_ransac`: Umeyama's closed form (Umeyama 1991, "Least-squares estimation
  of transformation parameters between two point patterns", eqs. 40-42) inside RANSAC on
  minimal sets of three, refitted on the inliers; the RMS residual of the inliers is the
  fit's residual.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from .sample import DatasetSample

Array = npt.NDArray[np.float64]


class PositionSource:
    """Where the drone's positions came from (the strings go into report.json)."""

    TRUTH = "ground truth"
    TELEMETRY = "telemetry"


def body_rotation(roll_rad: float, pitch_rad: float, yaw_rad: float) -> Array:
    """World-from-body rotation (3, 3) of REP-103 angles: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll_rad), math.sin(roll_rad)
    cp, sp = math.cos(pitch_rad), math.sin(pitch_rad)
    cy, sy = math.cos(yaw_rad), math.sin(yaw_rad)
    rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    out: Array = rz @ ry @ rx
    return out


@dataclass(frozen=True, slots=True)
class DronePositions:
    """The drone's centre for each photo, (N, 3) metres in the world frame, its attitude
    (N, 3) as (roll, pitch, yaw) radians, and where they came from (`PositionSource`)."""

    position_m: Array
    attitude_rad: Array
    source: str


def drone_positions(samples: Sequence[DatasetSample]) -> DronePositions | None:
    """The drone's position and attitude at each photo, or None when some photo has
    neither ground truth nor telemetry (nothing to take the scale from).

    Ground truth is used when every photo has it; otherwise every photo is dead-reckoned
    from telemetry, starting at (0, 0, altitude) (a real drone knows no absolute
    position), so the two kinds are never mixed in one fit.
    """
    if samples and all(s.truth_pose is not None for s in samples):
        poses = [s.truth_pose for s in samples if s.truth_pose is not None]
        return DronePositions(
            np.array([(p.x_m, p.y_m, p.z_m) for p in poses]),
            np.array([(p.roll_rad, p.pitch_rad, p.yaw_rad) for p in poses]),
            PositionSource.TRUTH,
        )
    telemetry = [s.telemetry for s in samples]
    if not samples or any(t is None for t in telemetry):
        return None
    rows = [(0.0, 0.0)]
    for prev_s, cur_s in itertools.pairwise(samples):
        prev, cur = prev_s.telemetry, cur_s.telemetry
        assert prev is not None and cur is not None
        dt_s = max(0.0, cur_s.capture_time_s - prev_s.capture_time_s)
        step = (_world_velocity(prev.yaw_rad, prev.vx_m_s, prev.vy_m_s)
                + _world_velocity(cur.yaw_rad, cur.vx_m_s, cur.vy_m_s)) * (dt_s / 2)  # fmt: skip
        rows.append((rows[-1][0] + float(step[0]), rows[-1][1] + float(step[1])))
    tele = [t for t in telemetry if t is not None]
    return DronePositions(
        np.array([(x, y, t.altitude_m) for (x, y), t in zip(rows, tele, strict=True)]),
        np.array([(t.roll_rad, t.pitch_rad, t.yaw_rad) for t in tele]),
        PositionSource.TELEMETRY,
    )


def _world_velocity(yaw_rad: float, vx_m_s: float, vy_m_s: float) -> Array:
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return np.array([c * vx_m_s - s * vy_m_s, s * vx_m_s + c * vy_m_s])


def camera_positions_m(drone: DronePositions, mount_m: tuple[float, float, float]) -> Array:
    """The camera's optical centre (N, 3) per photo: the drone's centre plus the mount
    offset (body FLU, metres) rotated by the drone's attitude."""
    offset = np.asarray(mount_m, dtype=np.float64)
    out = np.array(
        [
            p + body_rotation(float(a[0]), float(a[1]), float(a[2])) @ offset
            for p, a in zip(drone.position_m, drone.attitude_rad, strict=True)
        ]
    ).reshape(-1, 3)
    return out


@dataclass(frozen=True, slots=True)
class Similarity:
    """x_world = scale * rotation @ x_model + translation (rotation (3, 3), proper)."""

    scale: float
    rotation: Array
    translation: Array

    def apply(self, points: Array) -> Array:
        """Points (N, 3) mapped by the transform."""
        out: Array = self.scale * points @ self.rotation.T + self.translation
        return out

    def matrix(self) -> Array:
        """The (3, 4) matrix [scale * rotation | translation]."""
        return np.hstack([self.scale * self.rotation, self.translation.reshape(3, 1)])


def umeyama(src: Array, dst: Array) -> Similarity:
    """The least-squares similarity mapping src (N, 3) onto dst (N, 3), N >= 3.

    Raises:
        ValueError: shapes differ, fewer than 3 points, or the source points are all
            at one place (no scale can be found).
    """
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 3:
        raise ValueError(f"need two (N, 3) arrays of one shape, got {src.shape} and {dst.shape}")
    if len(src) < 3:
        raise ValueError(f"need at least 3 point pairs, got {len(src)}")
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    xs, xd = src - mu_s, dst - mu_d
    var_s = float((xs**2).sum()) / len(src)
    if var_s < 1e-18:
        raise ValueError("the source points coincide: no scale can be found")
    cov = xd.T @ xs / len(src)  # Umeyama eq. 38
    u, d, vt = np.linalg.svd(cov)
    s = np.eye(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        s[2, 2] = -1.0  # eq. 39: a reflection is no rotation
    rotation = u @ s @ vt  # eq. 40
    scale = float(np.trace(np.diag(d) @ s)) / var_s  # eq. 42
    translation = mu_d - scale * rotation @ mu_s  # eq. 41
    return Similarity(scale, rotation, translation)


@dataclass(frozen=True, slots=True)
class SimilarityFit:
    """A robust fit: the transform, which pairs are inliers, the RMS residual of the
    inliers and of all pairs (metres in dst's units)."""

    transform: Similarity
    inliers: npt.NDArray[np.bool_]
    inlier_rms_m: float
    all_rms_m: float


def fit_similarity_ransac(
    src: Array,
    dst: Array,
    rng: np.random.Generator,
    *,
    inlier_threshold_m: float = 0.25,
    iterations: int = 200,
) -> SimilarityFit:
    """A similarity from src (N, 3) to dst (N, 3) robust to outlying pairs.

    RANSAC over minimal samples of 3 pairs, scored by the inlier count within
    inlier_threshold_m (then by the inliers' squared error), refitted by `umeyama` on the
    inliers of the best sample. With fewer than 3 inliers every pair is used.

    Raises:
        ValueError: see `umeyama`; a threshold or iteration count that is not positive.
    """
    if not (math.isfinite(inlier_threshold_m) and inlier_threshold_m > 0):
        raise ValueError(f"inlier_threshold_m must be positive, got {inlier_threshold_m}")
    if iterations < 1:
        raise ValueError(f"iterations must be >= 1, got {iterations}")
    best = umeyama(src, dst)
    best_inliers = _inliers(best, src, dst, inlier_threshold_m)
    best_score = _score(best, src, dst, best_inliers)
    n = len(src)
    for _ in range(iterations if n > 3 else 0):
        pick = rng.choice(n, size=3, replace=False)
        try:
            candidate = umeyama(src[pick], dst[pick])
        except ValueError:
            continue
        inliers = _inliers(candidate, src, dst, inlier_threshold_m)
        score = _score(candidate, src, dst, inliers)
        if score > best_score:
            best, best_inliers, best_score = candidate, inliers, score
    if best_inliers.sum() >= 3:
        try:
            refit = umeyama(src[best_inliers], dst[best_inliers])
        except ValueError:
            refit = best
        # The refit may gather more inliers; take them once more.
        inliers = _inliers(refit, src, dst, inlier_threshold_m)
        if inliers.sum() >= best_inliers.sum():
            best, best_inliers = refit, inliers
    else:
        best_inliers = np.ones(n, dtype=bool)
    error = np.linalg.norm(best.apply(src) - dst, axis=1)
    return SimilarityFit(
        best,
        best_inliers,
        float(np.sqrt(np.mean(error[best_inliers] ** 2))),
        float(np.sqrt(np.mean(error**2))),
    )


def _inliers(t: Similarity, src: Array, dst: Array, threshold_m: float) -> npt.NDArray[np.bool_]:
    out: npt.NDArray[np.bool_] = np.linalg.norm(t.apply(src) - dst, axis=1) <= threshold_m
    return out


def _score(t: Similarity, src: Array, dst: Array, inliers: npt.NDArray[np.bool_]) -> float:
    # More inliers wins; among equals, the smaller squared error (a fraction below 1).
    error = float((np.linalg.norm(t.apply(src[inliers]) - dst[inliers], axis=1) ** 2).sum())
    return float(inliers.sum()) - error / (1.0 + error)


def rms_m(a: Array, b: Array) -> float:
    """The RMS distance between matching rows of two (N, 3) arrays (nan when empty)."""
    if len(a) == 0:
        return math.nan
    return float(np.sqrt(np.mean(np.sum((a - b) ** 2, axis=1))))
