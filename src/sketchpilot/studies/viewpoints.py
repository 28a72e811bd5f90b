"""Where in the room a study's "face" targets can be satisfied, and how far apart.

A navigation study is only a navigation study if each target needs its own viewpoint:
if one hover spot satisfies "face the alarm" and "face the ball", the flight is a
straight line out and back. `viewpoints` samples the room on a grid and keeps the
camera positions from which a FACE target's geometric conditions can hold for a
hovering drone (its camera level, turned towards the object):

- the distance to the object's centre within `distance_m` +- `distance_tolerance_m`;
- the drone's azimuth around the object within `approach_tolerance_deg` of
  `approach_deg` (when the target sets one);
- the object's elevation small enough to be centred: a level camera sees a point at
  elevation e at tan(e) / (2 tan(vfov / 2)) of the image height from its centre, so
  |tan(e)| <= 2 * centre_tolerance * tan(vfov / 2);
- inside the room, at least `margin_m` from the walls, floor and ceiling, and out of
  the furniture's boxes grown by that margin.

`separation_m` is the smallest distance between two such sets (a KD-tree query), the
figure the study files are checked against (tests/unit/studies).
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from sketchpilot.sim.world import World

from .study import Target, TargetKind


def vertical_fov_rad(hfov_deg: float, width_px: int, height_px: int) -> float:
    """The vertical field of view of a pinhole camera with square pixels."""
    return 2.0 * math.atan(math.tan(math.radians(hfov_deg) / 2.0) * height_px / width_px)


def room_grid(world: World, step_m: float, margin_m: float) -> npt.NDArray[np.float64]:
    """Free camera positions on a grid: (N, 3) world-frame points, metres."""
    lx, ly, lz = world.size_m
    xs = np.arange(-lx / 2 + margin_m, lx / 2 - margin_m + 1e-9, step_m)
    ys = np.arange(-ly / 2 + margin_m, ly / 2 - margin_m + 1e-9, step_m)
    zs = np.arange(margin_m, lz - margin_m + 1e-9, step_m)
    grid = np.stack(np.meshgrid(xs, ys, zs, indexing="ij"), axis=-1).reshape(-1, 3)
    free = np.ones(len(grid), dtype=bool)
    for obj in world.objects:
        for part in obj.parts:
            low, high = part.extent_m()
            inside = np.all((grid > low - margin_m) & (grid < high + margin_m), axis=1)
            free &= ~inside
    out: npt.NDArray[np.float64] = grid[free]
    return out


def viewpoints(
    target: Target,
    world: World,
    vfov_rad: float,
    *,
    step_m: float = 0.05,
    margin_m: float = 0.25,
) -> npt.NDArray[np.float64]:
    """The grid points (N, 3) from which `target` (kind FACE) can be satisfied.

    Raises:
        ValueError: not a FACE target, or an object the world does not have.
    """
    if target.kind is not TargetKind.FACE or target.object is None:
        raise ValueError(f"only 'face' targets have viewpoints, not {target.kind.value!r}")
    centre = np.array(world.object(target.object).center_m)
    grid = room_grid(world, step_m, margin_m)
    offset = grid - centre
    horizontal = np.hypot(offset[:, 0], offset[:, 1])
    distance = np.linalg.norm(offset, axis=1)
    keep = np.abs(distance - target.distance_m) <= target.distance_tolerance_m
    max_tan = 2.0 * target.centre_tolerance * math.tan(vfov_rad / 2.0)
    keep &= np.abs(offset[:, 2]) <= max_tan * horizontal
    if target.approach_deg is not None:
        around = np.degrees(np.arctan2(offset[:, 1], offset[:, 0]))
        off = np.abs((around - target.approach_deg + 180.0) % 360.0 - 180.0)
        keep &= off <= target.approach_tolerance_deg
    out: npt.NDArray[np.float64] = grid[keep]
    return out


def separation_m(a: npt.NDArray[np.float64], b: npt.NDArray[np.float64]) -> float:
    """The smallest distance between a point of `a` and a point of `b` (metres).

    Raises:
        ValueError: either set is empty (that target cannot be satisfied at all).
    """
    if len(a) == 0 or len(b) == 0:
        raise ValueError("a target has no viewpoint in the room: it cannot be reached")
    distances, _ = cKDTree(b).query(a, k=1)
    return float(np.min(distances))
