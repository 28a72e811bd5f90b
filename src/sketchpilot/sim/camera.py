"""The front camera: offscreen rendering and ground-truth projection of named objects.

`FrontCamera` renders the MuJoCo camera "front" into a BGR uint8 image of shape
(height, width, 3) with MuJoCo's offscreen renderer (EGL or OSMesa through Mesa, on the
CPU), and projects every named object of the world into that image with the same pinhole
model, giving its box, whether it is visible (in front, inside the image, not fully
hidden behind something else: checked by casting rays to it) and its distance.

Import this module only in a process where the OpenGL backend has been chosen: see
`sketchpilot.sim.gl`.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from sketchpilot.geometry import BoxPx, Pose
from sketchpilot.sim.config import CameraParams
from sketchpilot.sim.gl import mujoco
from sketchpilot.sim.truth import ObjectTruth
from sketchpilot.sim.world import World

# Points closer than this in front of the camera are projected as if at this depth.
_NEAR_M = 0.02
# Ray groups: skip group 1, where the ball's textured (and ray-transparent) mesh lives.
_RAY_GROUPS = np.array([1, 0, 1, 1, 1, 1], dtype=np.uint8)
# Rays per object part for the occlusion check: the centre and a few hull points.
_RAYS_PER_PART = 6


@dataclass(frozen=True, slots=True)
class _ObjectGeometry:
    name: str
    label: str
    center_m: npt.NDArray[np.float64]  # (3,)
    hull_m: npt.NDArray[np.float64]  # (N, 3): sample points on the surface
    ray_targets_m: npt.NDArray[np.float64]  # (K, 3): points to cast occlusion rays at
    geom_ids: frozenset[int]


class FrontCamera:
    """Renders the drone's front camera and projects the world's objects into it."""

    def __init__(
        self, model: object, world: World, params: CameraParams, drone_body_id: int
    ) -> None:
        self._model = model
        self._params = params
        self._drone_body_id = drone_body_id
        self._cam_id = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, "front"))
        if self._cam_id < 0:
            raise ValueError("the model has no camera named 'front'")
        self._renderer: mujoco.Renderer | None = None
        self._focal_px = params.info.focal_px
        self._objects = tuple(self._object_geometry(model, obj) for obj in world.objects)
        self._geomid = np.zeros(1, dtype=np.int32)
        self._noise_bank: npt.NDArray[np.int16] | None = None
        self._finalizer: weakref.finalize[[], FrontCamera] | None = None

    def _object_geometry(self, model: object, obj: object) -> _ObjectGeometry:
        from sketchpilot.sim.world import WorldObject

        assert isinstance(obj, WorldObject)
        ids = set()
        targets = []
        for i, part in enumerate(obj.parts):
            gid = int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"{obj.name}/{i}"))
            if gid < 0:
                raise ValueError(f"the model has no geom for {obj.name}/{i}")
            ids.add(gid)
            pts = part.sample_points_m()
            centre = np.array(part.pos_m)
            pick = np.linspace(0, len(pts) - 1, _RAYS_PER_PART - 1).astype(int)
            # Aim a little inside the hull so a ray to a corner does not miss the part.
            targets.append(centre)
            targets.extend(centre + 0.8 * (pts[pick] - centre))
        hull = obj.sample_points_m()
        return _ObjectGeometry(
            obj.name, obj.label, np.array(obj.center_m), hull, np.array(targets), frozenset(ids)
        )

    # ------------------------------------------------------------------ rendering

    def render(self, data: object, rng: np.random.Generator | None = None) -> npt.NDArray[np.uint8]:
        """The current view as (height, width, 3) uint8 BGR, C-contiguous."""
        if self._renderer is None:
            self._renderer = mujoco.Renderer(
                self._model, height=self._params.height_px, width=self._params.width_px
            )
            # MuJoCo's OSMesa backend raises from Renderer.__del__ when the renderer is
            # only freed during interpreter shutdown (PyOpenGL can no longer import its
            # array handlers then). A finalizer closes it at exit, while it still can.
            self._finalizer = weakref.finalize(self, self._renderer.close)
        self._renderer.update_scene(data, camera=self._cam_id)
        rgb = self._renderer.render()
        # cv2 swaps the channels about 50x faster than a numpy slice and copy.
        bgr: npt.NDArray[np.uint8] = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
        if self._params.image_noise_std > 0 and rng is not None:
            bgr = self._add_noise(bgr, rng)
        return bgr

    def _add_noise(
        self, image: npt.NDArray[np.uint8], rng: np.random.Generator
    ) -> npt.NDArray[np.uint8]:
        # Drawing fresh Gaussian noise for every pixel costs more than the render; a bank
        # of noise twice the image size, read at a random offset, looks the same.
        h, w = image.shape[:2]
        if self._noise_bank is None:
            bank = rng.normal(0.0, self._params.image_noise_std, (2 * h, 2 * w, 3))
            self._noise_bank = np.round(bank).astype(np.int16)
        oy, ox = int(rng.integers(0, h)), int(rng.integers(0, w))
        noisy = image.astype(np.int16) + self._noise_bank[oy : oy + h, ox : ox + w]
        out: npt.NDArray[np.uint8] = np.clip(noisy, 0, 255).astype(np.uint8)
        return out

    def close(self) -> None:
        """Release the renderer's OpenGL context (safe to call twice)."""
        if self._renderer is not None and self._finalizer is not None:
            self._finalizer()
            self._renderer = None

    # ------------------------------------------------------------------ ground truth

    def camera_pose(self, data: object) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(position (3,), rotation (3, 3) whose columns are the camera's x right, y up,
        z backwards axes in the world frame), as MuJoCo defines camera frames."""
        pos = np.array(data.cam_xpos[self._cam_id])  # type: ignore[attr-defined]
        rot = np.array(data.cam_xmat[self._cam_id]).reshape(3, 3)  # type: ignore[attr-defined]
        return pos, rot

    def project(
        self, points_m: npt.NDArray[np.float64], cam_pos: npt.NDArray[np.float64],
        cam_rot: npt.NDArray[np.float64],
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:  # fmt: skip
        """World points (N, 3) -> (pixels (N, 2) as x right / y down, depth (N,) in m)."""
        local = (points_m - cam_pos) @ cam_rot
        depth = -local[:, 2]
        safe = np.maximum(depth, _NEAR_M)
        f = self._focal_px
        u = self._params.width_px / 2 + f * local[:, 0] / safe
        v = self._params.height_px / 2 - f * local[:, 1] / safe
        return np.stack([u, v], axis=1), depth

    def objects(self, model: object, data: object, pose: Pose) -> tuple[ObjectTruth, ...]:
        """Every named object as this frame sees it."""
        cam_pos, cam_rot = self.camera_pose(data)
        w, h = self._params.width_px, self._params.height_px
        out = []
        for obj in self._objects:
            px, depth = self.project(obj.hull_m, cam_pos, cam_rot)
            box: BoxPx | None = None
            if (depth > _NEAR_M).any():
                x0, y0 = px.min(axis=0)
                x1, y1 = px.max(axis=0)
                if x1 > x0 and y1 > y0:
                    box = BoxPx.from_corners(float(x0), float(y0), float(x1), float(y1)).clipped(
                        w, h
                    )
            visible = box is not None and self._unoccluded(model, data, obj, cam_pos, cam_rot)
            offset = obj.center_m - cam_pos
            out.append(
                ObjectTruth(
                    name=obj.name,
                    label=obj.label,
                    box_px=box if visible else None,
                    visible=visible,
                    position_m=(
                        float(obj.center_m[0]),
                        float(obj.center_m[1]),
                        float(obj.center_m[2]),
                    ),
                    distance_m=float(np.linalg.norm(offset)),
                    bearing_rad=math.atan2(obj.center_m[1] - pose.y_m, obj.center_m[0] - pose.x_m),
                )
            )
        return tuple(out)

    def _unoccluded(
        self, model: object, data: object, obj: _ObjectGeometry, cam_pos: npt.NDArray[np.float64],
        cam_rot: npt.NDArray[np.float64],
    ) -> bool:  # fmt: skip
        """True when a ray from the camera reaches the object first at some target point
        that projects inside the image."""
        px, depth = self.project(obj.ray_targets_m, cam_pos, cam_rot)
        w, h = self._params.width_px, self._params.height_px
        for target, (u, v), d in zip(obj.ray_targets_m, px, depth, strict=True):
            if d <= _NEAR_M or not (0 <= u < w and 0 <= v < h):
                continue
            vec = target - cam_pos
            mujoco.mj_ray(
                model, data, cam_pos, vec, _RAY_GROUPS, 1, self._drone_body_id, self._geomid
            )
            if int(self._geomid[0]) in obj.geom_ids:
                return True
        return False
