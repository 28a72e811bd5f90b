"""What a reconstruction writes, and the metric alignment it writes it in.

``DIR/reconstruction/``:

- ``sparse/0/`` the COLMAP model (cameras.bin, images.bin, points3D.bin, rigs.bin,
  frames.bin) and ``text/`` the same as COLMAP's text files, in metres in the drone's
  world frame (x, y on the floor, z up) when the drone's positions were known;
- ``transforms.json`` in nerfstudio's layout: the intrinsics (``fl_x``, ``fl_y``, ``cx``,
  ``cy``, ``w``, ``h``, OpenCV distortion ``k1 k2 p1 p2``), and one frame per registered
  photo with ``file_path`` (relative to the file: ``../images/000001.jpg``) and
  ``transform_matrix``, the 4x4 camera-to-world matrix in nerfstudio's (OpenGL) camera
  axes: x right, y up, z backwards. Extra fields: each frame's ``box_px`` (the target's
  box, x, y, w, h in pixels), ``label`` and ``sample_index``; ``ply_file_path``;
- ``points.ply``: the sparse points with their colours (COLMAP's PLY export);
- ``report.json``: see `ReconstructionReport.to_json`;
- ``preview.png``: the points and the camera positions from above and from the side.
"""

from __future__ import annotations

import io
import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pycolmap
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from sketchpilot.drone.api import CameraInfo

from .reconstruct_align import Array, DronePositions, fit_similarity_ransac
from .reconstruct_layout import POINTS_FILE, PREVIEW_FILE, REPORT_FILE, TRANSFORMS_FILE
from .sample import DatasetSample
from .store import IMAGES_DIR, write_atomic

REPORT_FORMAT_VERSION = 1
# OpenCV camera axes (x right, y down, z forward) to OpenGL's (x right, y up, z back).
_CV_TO_GL = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True, slots=True)
class Fit:
    """The metric alignment: where the positions came from, the scale it applied (model
    units to metres), the RMS residual of its inliers and of every registered photo
    (metres), and how many of them were inliers."""

    source: str
    scale: float
    residual_rms_m: float
    all_rms_m: float
    inliers: int
    photos: int


def align_model(
    model: pycolmap.Reconstruction,
    names: Sequence[str],
    centers_m: Array,
    drone: DronePositions,
    inlier_m: Mapping[str, float],
    seed: int,
) -> Fit | None:
    """Move `model` (in place) onto the camera positions by a robust similarity.

    Returns None (the model is left in COLMAP's units) with fewer than 3 registered
    photos or when they are all at one place.
    """
    src, dst = [], []
    for i, name in enumerate(names):
        image = model.find_image_with_name(name)
        if image is not None and image.has_pose:
            src.append(image.projection_center())
            dst.append(centers_m[i])
    if len(src) < 3:
        return None
    rng = np.random.default_rng(seed)
    try:
        fit = fit_similarity_ransac(
            np.array(src), np.array(dst), rng, inlier_threshold_m=inlier_m[drone.source]
        )
    except ValueError:
        return None
    t = fit.transform
    model.transform(pycolmap.Sim3d(t.scale, pycolmap.Rotation3d(t.rotation), t.translation))
    return Fit(
        drone.source, t.scale, fit.inlier_rms_m, fit.all_rms_m, int(fit.inliers.sum()), len(src)
    )


@dataclass(frozen=True, slots=True)
class ReconstructionReport:
    """What a reconstruction achieved (report.json). registered: per photo, in order."""

    directory: Path
    images: int
    registered: tuple[bool, ...]
    sample_indices: tuple[int, ...]
    points: int
    mean_reprojection_error_px: float
    mean_track_length: float
    models: int
    intrinsics: str  # "saved" or "estimated"
    dropped_pairs: int
    fit: Fit | None
    timings_s: Mapping[str, float]
    total_s: float

    @property
    def registered_count(self) -> int:
        return sum(self.registered)

    @property
    def registered_share(self) -> float:
        return self.registered_count / self.images if self.images else 0.0

    def to_json(self) -> dict[str, Any]:
        fit = self.fit
        return {
            "version": REPORT_FORMAT_VERSION,
            "images": self.images,
            "registered": self.registered_count,
            "registered_share": self.registered_share,
            "points": self.points,
            "mean_reprojection_error_px": _finite(self.mean_reprojection_error_px),
            "mean_track_length": _finite(self.mean_track_length),
            "models": self.models,
            "intrinsics": self.intrinsics,
            "dropped_pairs": self.dropped_pairs,
            "metric": fit is not None,
            "fit": None
            if fit is None
            else {
                "positions": fit.source,
                "scale": fit.scale,
                "residual_rms_m": fit.residual_rms_m,
                "all_rms_m": fit.all_rms_m,
                "inliers": fit.inliers,
                "photos": fit.photos,
            },
            "timings_s": dict(self.timings_s),
            "total_s": self.total_s,
            "photos": [
                {"index": i, "image_file": f"{IMAGES_DIR}/{i:06d}.jpg", "registered": r}
                for i, r in zip(self.sample_indices, self.registered, strict=True)
            ],
        }


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def export(
    work: Path,
    model: pycolmap.Reconstruction,
    samples: Sequence[DatasetSample],
    names: Sequence[str],
    *,
    camera: CameraInfo | None,
    fit: Fit | None,
    models: int,
    dropped_pairs: int,
    timings_s: Mapping[str, float],
    total_s: float,
) -> ReconstructionReport:
    """Write every file of the module docstring into `work`; returns the report."""
    sparse = work / "sparse" / "0"
    sparse.mkdir(parents=True)
    model.write_binary(str(sparse))
    text = work / "text"
    text.mkdir()
    model.write_text(str(text))
    model.export_PLY(str(work / POINTS_FILE))
    registered = []
    for name in names:
        image = model.find_image_with_name(name)
        registered.append(image is not None and bool(image.has_pose))
    write_atomic(work / TRANSFORMS_FILE, transforms_json(model, samples, names, fit is not None))
    report = ReconstructionReport(
        directory=work.parent / "reconstruction",
        images=len(samples),
        registered=tuple(registered),
        sample_indices=tuple(s.index for s in samples),
        points=model.num_points3D(),
        mean_reprojection_error_px=float(model.compute_mean_reprojection_error()),
        mean_track_length=float(model.compute_mean_track_length()),
        models=models,
        intrinsics="saved" if camera is not None else "estimated",
        dropped_pairs=dropped_pairs,
        fit=fit,
        timings_s=timings_s,
        total_s=total_s,
    )
    body = json.dumps(report.to_json(), indent=1, allow_nan=False) + "\n"
    write_atomic(work / REPORT_FILE, body.encode())
    write_atomic(work / PREVIEW_FILE, preview_png(model, metric=fit is not None))
    return report


def camera_to_world_gl(cam_from_world: Array) -> Array:
    """The 4x4 camera-to-world matrix in OpenGL camera axes of a COLMAP (3, 4)
    cam_from_world matrix (OpenCV camera axes)."""
    r, t = cam_from_world[:, :3], cam_from_world[:, 3]
    out = np.eye(4)
    out[:3, :3] = r.T @ _CV_TO_GL
    out[:3, 3] = -r.T @ t
    return out


def transforms_json(
    model: pycolmap.Reconstruction,
    samples: Sequence[DatasetSample],
    names: Sequence[str],
    metric: bool,
) -> bytes:
    """transforms.json (nerfstudio's layout; see the module docstring) as bytes."""
    camera = next(iter(model.cameras.values()))
    params = list(camera.params)
    if camera.model_name == "PINHOLE":
        fx, fy, cx, cy, k1 = params[0], params[1], params[2], params[3], 0.0
    else:  # SIMPLE_RADIAL: f, cx, cy, k
        fx, fy, cx, cy, k1 = params[0], params[0], params[1], params[2], params[3]
    frames = []
    for sample, name in zip(samples, names, strict=True):
        image = model.find_image_with_name(name)
        if image is None or not image.has_pose:
            continue
        c2w = camera_to_world_gl(np.asarray(image.cam_from_world().matrix()))
        frames.append(
            {
                "file_path": f"../{sample.image_file}",
                "transform_matrix": c2w.tolist(),
                "colmap_im_id": int(image.image_id),
                "sample_index": sample.index,
                "label": sample.label,
                "box_px": sample.box_px.as_list(),
            }
        )
    value = {
        "camera_model": "OPENCV",
        "fl_x": fx,
        "fl_y": fy,
        "cx": cx,
        "cy": cy,
        "w": int(camera.width),
        "h": int(camera.height),
        "k1": k1,
        "k2": 0.0,
        "p1": 0.0,
        "p2": 0.0,
        "ply_file_path": POINTS_FILE,
        "metric_scale": metric,
        "frames": frames,
    }
    return (json.dumps(value, indent=1, allow_nan=False) + "\n").encode()


def preview_png(model: pycolmap.Reconstruction, *, metric: bool) -> bytes:
    """The points and camera centres from above (x, y) and from the side (x, z), PNG."""
    points = model.points3D
    xyz = np.array([p.xyz for p in points.values()]).reshape(-1, 3)
    rgb = np.array([p.color for p in points.values()], dtype=np.float64).reshape(-1, 3) / 255
    centers = np.array([model.image(i).projection_center() for i in model.reg_image_ids()]).reshape(
        -1, 3
    )
    if len(xyz):
        # Keep the figure about the object: drop the farthest 2% of points (stray ones).
        spread = np.linalg.norm(xyz - np.median(xyz, axis=0), axis=1)
        keep = spread <= np.quantile(spread, 0.98)
        xyz, rgb = xyz[keep], rgb[keep]
    figure = Figure(figsize=(10, 5), dpi=100)
    FigureCanvasAgg(figure)
    unit = "m" if metric else "model units"
    for k, (axis_y, title) in enumerate(((1, "from above"), (2, "from the side"))):
        ax = figure.add_subplot(1, 2, k + 1)
        ax.scatter(xyz[:, 0], xyz[:, axis_y], s=1, c=rgb if len(rgb) else None, label="points")
        ax.plot(centers[:, 0], centers[:, axis_y], "r.-", ms=5, lw=0.6, label="cameras")
        ax.set_title(f"{len(xyz)} points, {len(centers)} cameras, {title}")
        ax.set_xlabel(f"x ({unit})")
        ax.set_ylabel(f"{'yz'[k]} ({unit})")
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, lw=0.3)
        ax.legend(loc="upper right", fontsize=8)
    figure.tight_layout()
    buffer = io.BytesIO()
    figure.savefig(buffer, format="png")
    return buffer.getvalue()
