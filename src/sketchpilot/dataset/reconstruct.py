"""Structure from motion on a collection: a COLMAP model in metres, for 3D tools.

`reconstruct(DIR)` runs COLMAP (pycolmap, on the CPU) on the photos a collection lists
and writes ``DIR/reconstruction/`` (see `sketchpilot.dataset.reconstruct_export` for the
files). The steps, each reported to the `progress` callback:

1. check: the folder is a collection that no collector is writing (it takes the
   collection's lock for a moment), with at least `min_images` photos;
2. extract: SIFT features, with the camera's saved intrinsics (``camera.json``) held
   fixed, or estimated by COLMAP when the collection has none;
3. match: exhaustive (every pair) or sequential (each photo with its next `overlap`);
4. verify: pairs whose matches contradict the drone's own camera poses are dropped
   (`sketchpilot.dataset.reconstruct_pairs`: repeated textures otherwise fold the loop);
5. map: incremental mapping, with the camera positions as pose priors;
6. align: a robust similarity onto the camera positions (`reconstruct_align`), so the
   model is in metres in the drone's world frame, and its residual;
7. export: the model, transforms.json, points.ply, report.json and a preview figure.

Everything is built in a hidden folder beside the collection's files and renamed into
place at the end: a failure leaves the collection, and any earlier reconstruction,
exactly as they were.
"""

from __future__ import annotations

import enum
import fcntl
import logging
import math
import os
import shutil
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pycolmap

from sketchpilot.drone.api import CameraInfo
from sketchpilot.errors import CollectionError, ReconstructionError

from .camera import read_camera
from .reconstruct_align import (
    DronePositions,
    PositionSource,
    camera_positions_m,
    drone_positions,
)
from .reconstruct_export import Fit, ReconstructionReport, align_model, export
from .reconstruct_layout import RECONSTRUCTION_DIR, Matcher
from .reconstruct_pairs import camera_pose, consistent_matches, fundamental_from_poses
from .sample import DatasetSample
from .store import IMAGES_DIR, SAMPLES_FILE, read_collection

log = logging.getLogger(__name__)

_WORK_DIR = ".reconstruction.partial"
_OLD_DIR = ".reconstruction.old"
# Prior position uncertainty, 1 sigma in metres, per source: the simulator's truth is
# exact (2 cm stands for the frame-to-pose timing); dead reckoning drifts.
_PRIOR_SIGMA_M = {PositionSource.TRUTH: 0.02, PositionSource.TELEMETRY: 0.5}
# The similarity fit's inlier distance, metres, per source.
_FIT_INLIER_M = {PositionSource.TRUTH: 0.1, PositionSource.TELEMETRY: 0.75}
# The pair check's threshold grows with the priors' uncertainty (a multiple of it). For
# dead reckoning: on a flown 60-photo orbit with its truth removed, 6 and 12 px both gave
# a model within 0.3 cm of the truth's shape, 24 px let folded pairs through (42 cm).
_PAIR_CHECK_SCALE = {PositionSource.TRUTH: 1.0, PositionSource.TELEMETRY: 2.0}
_EXTRACT_CHUNK = 8


class Stage(enum.Enum):
    CHECK = "check"
    EXTRACT = "extract"
    MATCH = "match"
    VERIFY = "verify"
    MAP = "map"
    ALIGN = "align"
    EXPORT = "export"


@dataclass(frozen=True, slots=True)
class Progress:
    """Where a reconstruction is: its stage, and done of total steps in it (photos
    extracted or registered; 0 of 1 then 1 of 1 for stages without steps)."""

    stage: Stage
    done: int
    total: int

    @property
    def fraction(self) -> float:
        return 0.0 if self.total <= 0 else min(1.0, self.done / self.total)


@dataclass(frozen=True, slots=True)
class ReconstructOptions:
    """How to reconstruct.

    matcher: see `Matcher`. overlap: for sequential matching, how many following photos
    each is matched with (1-100). threads: CPU threads for COLMAP (-1: all cores).
    min_images: fewer photos than this are refused (>= 3). max_features: SIFT features
    per photo (256-32768). pair_check_px: the Sampson distance within which a match
    agrees with the drone's poses (> 0; scaled up for dead-reckoned positions); None
    turns the check off. seed: for COLMAP's and the fit's random choices.

    Raises:
        ValueError: a value out of its range.
    """

    matcher: Matcher = Matcher.EXHAUSTIVE
    overlap: int = 10
    threads: int = -1
    min_images: int = 8
    max_features: int = 4096
    pair_check_px: float | None = 4.0
    seed: int = 0

    def __post_init__(self) -> None:
        if not 1 <= self.overlap <= 100:
            raise ValueError(f"overlap must be 1-100 photos, got {self.overlap}")
        if self.threads == 0 or self.threads < -1:
            raise ValueError(f"threads must be -1 (all) or a positive count, got {self.threads}")
        if self.min_images < 3:
            raise ValueError(f"min_images must be at least 3, got {self.min_images}")
        if not 256 <= self.max_features <= 32768:
            raise ValueError(f"max_features must be 256-32768, got {self.max_features}")
        if self.pair_check_px is not None and not (
            math.isfinite(self.pair_check_px) and self.pair_check_px > 0
        ):
            raise ValueError(f"pair_check_px must be positive, got {self.pair_check_px}")


ProgressCallback = Callable[[Progress], None]


def reconstruct(
    directory: Path,
    options: ReconstructOptions | None = None,
    progress: ProgressCallback | None = None,
    clock: Callable[[], float] = time.perf_counter,
) -> ReconstructionReport:
    """Build DIR/reconstruction/ from the collection in `directory` (blocking; minutes).

    clock: seconds, for the time taken (injected for tests).

    Raises:
        ReconstructionError: not a collection, being written, too few photos, or no
            model could be built (the collection and an earlier reconstruction stay).
    """
    opts = options or ReconstructOptions()
    report = progress or (lambda _p: None)
    start_s = clock()
    directory = Path(directory)
    report(Progress(Stage.CHECK, 0, 1))
    samples = _check(directory, opts)
    camera = _read_camera(directory)
    drone = drone_positions(samples)
    mount = camera.mount_m if camera is not None else (0.0, 0.0, 0.0)
    centers = None if drone is None else camera_positions_m(drone, mount)
    report(Progress(Stage.CHECK, 1, 1))
    work = directory / _WORK_DIR
    shutil.rmtree(work, ignore_errors=True)
    try:
        work.mkdir()
        database = work / "database.db"
        names = [s.image_file.removeprefix(f"{IMAGES_DIR}/") for s in samples]
        timings: dict[str, float] = {}
        t = clock()
        _extract(database, directory / IMAGES_DIR, names, camera, samples[0], opts, report)
        timings["extract_s"], t = clock() - t, clock()
        _match(database, opts, report)
        timings["match_s"], t = clock() - t, clock()
        dropped = 0
        if drone is not None and centers is not None and camera is not None:
            report(Progress(Stage.VERIFY, 0, 1))
            if opts.pair_check_px is not None:
                dropped = _drop_inconsistent_pairs(database, names, drone, centers, opts)
            _write_priors(database, names, drone, centers)
            report(Progress(Stage.VERIFY, 1, 1))
        timings["verify_s"], t = clock() - t, clock()
        model, models = _map(database, directory / IMAGES_DIR, work, names, drone, opts, report)
        timings["map_s"], t = clock() - t, clock()
        report(Progress(Stage.ALIGN, 0, 1))
        fit: Fit | None = None
        if drone is not None and centers is not None:
            fit = align_model(model, names, centers, drone, _FIT_INLIER_M, opts.seed)
        report(Progress(Stage.ALIGN, 1, 1))
        timings["align_s"] = clock() - t
        report(Progress(Stage.EXPORT, 0, 1))
        database.unlink()
        result = export(
            work,
            model,
            samples,
            names,
            camera=camera,
            fit=fit,
            models=models,
            dropped_pairs=dropped,
            timings_s=timings,
            total_s=clock() - start_s,
        )
        _swap_into_place(directory, work)
        report(Progress(Stage.EXPORT, 1, 1))
        return result
    except RuntimeError as exc:
        # COLMAP's own failures (its database, a photo it cannot read) come as these.
        shutil.rmtree(work, ignore_errors=True)
        raise ReconstructionError(
            f"COLMAP stopped: {exc} (the collection is unchanged; try again)"
        ) from exc
    except BaseException:
        shutil.rmtree(work, ignore_errors=True)
        raise


def _check(directory: Path, opts: ReconstructOptions) -> tuple[DatasetSample, ...]:
    if not (directory / SAMPLES_FILE).is_file():
        raise ReconstructionError(f"{directory} is not a sketchpilot collection")
    try:
        fd = os.open(directory / SAMPLES_FILE, os.O_RDONLY)
    except OSError as exc:
        raise ReconstructionError(f"cannot open {directory}: {exc.strerror}") from None
    try:
        try:
            # A collector holds this lock while it writes (dataset/store.py).
            fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
        except OSError:
            raise ReconstructionError(
                f"{directory} is still being collected: stop the collection, then build "
                "its 3D model"
            ) from None
        try:
            collection = read_collection(directory)
        except CollectionError as exc:
            raise ReconstructionError(str(exc)) from None
    finally:
        os.close(fd)
    count = len(collection.samples)
    if count < opts.min_images:
        raise ReconstructionError(
            f"{directory} has {count} photo{'s' * (count != 1)}: a 3D model needs at least "
            f"{opts.min_images} overlapping photos of the object from different places"
        )
    missing = [s.image_file for s in collection.samples if not collection.image_path(s).is_file()]
    if missing:
        raise ReconstructionError(f"{directory}: {missing[0]} is listed but missing")
    return collection.samples


def _read_camera(directory: Path) -> CameraInfo | None:
    try:
        camera = read_camera(directory)
    except CollectionError as exc:
        raise ReconstructionError(str(exc)) from None
    if camera is None:
        log.warning("%s has no camera.json: COLMAP estimates the focal length", directory)
    return camera


def _threads(opts: ReconstructOptions) -> int:
    return opts.threads if opts.threads > 0 else -1


def _extract(
    database: Path,
    images: Path,
    names: Sequence[str],
    camera: CameraInfo | None,
    first: DatasetSample,
    opts: ReconstructOptions,
    report: ProgressCallback,
) -> None:
    db = pycolmap.Database.open(database)
    try:
        if camera is not None:
            f = camera.focal_px
            w, h = camera.width_px, camera.height_px
            cam = pycolmap.Camera(model="PINHOLE", width=w, height=h, params=[f, f, w / 2, h / 2])
            cam.has_prior_focal_length = True
        else:
            w, h = first.width_px, first.height_px
            # COLMAP's own first guess for an unknown camera: 1.2 times the larger side.
            f = 1.2 * max(w, h)
            params = [f, w / 2, h / 2, 0.0]
            cam = pycolmap.Camera(model="SIMPLE_RADIAL", width=w, height=h, params=params)
        camera_id = db.write_camera(cam)
    finally:
        db.close()
    reader = pycolmap.ImageReaderOptions(existing_camera_id=camera_id)
    extraction = pycolmap.FeatureExtractionOptions(num_threads=_threads(opts))
    extraction.sift.max_num_features = opts.max_features
    for start in range(0, len(names), _EXTRACT_CHUNK):
        report(Progress(Stage.EXTRACT, start, len(names)))
        pycolmap.extract_features(
            database,
            images,
            image_names=list(names[start : start + _EXTRACT_CHUNK]),
            camera_mode=pycolmap.CameraMode.SINGLE,
            reader_options=reader,
            extraction_options=extraction,
            device=pycolmap.Device.cpu,
        )
    report(Progress(Stage.EXTRACT, len(names), len(names)))


def _match(database: Path, opts: ReconstructOptions, report: ProgressCallback) -> None:
    report(Progress(Stage.MATCH, 0, 1))
    matching = pycolmap.FeatureMatchingOptions(num_threads=_threads(opts))
    if opts.matcher is Matcher.SEQUENTIAL:
        pairing = pycolmap.SequentialPairingOptions(overlap=opts.overlap, quadratic_overlap=False)
        pycolmap.match_sequential(
            database, matching_options=matching, pairing_options=pairing, device=pycolmap.Device.cpu
        )
    else:
        pycolmap.match_exhaustive(database, matching_options=matching, device=pycolmap.Device.cpu)
    report(Progress(Stage.MATCH, 1, 1))


def _image_ids(db: pycolmap.Database, names: Sequence[str]) -> dict[str, pycolmap.Image]:
    by_name = {image.name: image for image in db.read_all_images()}
    return {name: by_name[name] for name in names if name in by_name}


def _drop_inconsistent_pairs(
    database: Path,
    names: Sequence[str],
    drone: DronePositions,
    centers: np.ndarray,
    opts: ReconstructOptions,
) -> int:
    """Drop or trim the verified pairs that contradict the drone's camera poses (see
    reconstruct_pairs); returns how many pairs were dropped."""
    assert opts.pair_check_px is not None
    threshold_px = opts.pair_check_px * _PAIR_CHECK_SCALE[drone.source]
    db = pycolmap.Database.open(database)
    try:
        images = _image_ids(db, names)
        index = {images[n].image_id: i for i, n in enumerate(names) if n in images}
        k = db.read_all_cameras()[0].calibration_matrix()
        poses = [camera_pose(drone.attitude_rad[i], centers[i]) for i in range(len(names))]
        keypoints = {
            image_id: np.asarray(db.read_keypoints(image_id)[:, :2], dtype=np.float64)
            for image_id in index
        }
        pair_ids, geometries = db.read_two_view_geometries()
        dropped = 0
        for pair_id, geometry in zip(pair_ids, geometries, strict=True):
            id1, id2 = pycolmap.pair_id_to_image_pair(pair_id)
            matches = geometry.inlier_matches
            if len(matches) == 0 or id1 not in index or id2 not in index:
                continue
            f = fundamental_from_poses(k, poses[index[id1]], poses[index[id2]])
            keep = consistent_matches(
                f,
                keypoints[id1][matches[:, 0]],
                keypoints[id2][matches[:, 1]],
                threshold_px=threshold_px,
                min_matches=15,
            )
            if keep is None:
                db.delete_two_view_geometry(id1, id2)
                dropped += 1
            elif not keep.all():
                geometry.inlier_matches = matches[keep]
                db.update_two_view_geometry(id1, id2, geometry)
        return dropped
    finally:
        db.close()


def _write_priors(
    database: Path, names: Sequence[str], drone: DronePositions, centers: np.ndarray
) -> None:
    sigma_m = _PRIOR_SIGMA_M[drone.source]
    db = pycolmap.Database.open(database)
    try:
        for name, image in _image_ids(db, names).items():
            prior = pycolmap.PosePrior(
                corr_data_id=image.data_id,
                position=centers[names.index(name)],
                position_covariance=np.eye(3) * sigma_m**2,
                coordinate_system=pycolmap.PosePriorCoordinateSystem.CARTESIAN,
            )
            db.write_pose_prior(prior)
    finally:
        db.close()


def _map(
    database: Path,
    images: Path,
    work: Path,
    names: Sequence[str],
    drone: DronePositions | None,
    opts: ReconstructOptions,
    report: ProgressCallback,
) -> tuple[pycolmap.Reconstruction, int]:
    """The largest model incremental mapping builds, and how many models it built."""
    options = pycolmap.IncrementalPipelineOptions(
        num_threads=_threads(opts),
        random_seed=opts.seed,
        use_prior_position=drone is not None,
        use_robust_loss_on_prior_position=drone is not None
        and drone.source == PositionSource.TELEMETRY,
        min_model_size=3,
    )
    known = _has_fixed_intrinsics(database)
    options.ba_refine_focal_length = not known
    options.ba_refine_extra_params = not known
    options.mapper.abs_pose_refine_focal_length = not known
    options.mapper.abs_pose_refine_extra_params = not known
    registered = 0
    report(Progress(Stage.MAP, 0, len(names)))

    def on_image() -> None:
        nonlocal registered
        registered += 1
        report(Progress(Stage.MAP, min(registered, len(names)), len(names)))

    sparse = work / "mapping"
    sparse.mkdir()
    models = pycolmap.incremental_mapping(
        database,
        images,
        sparse,
        options=options,
        initial_image_pair_callback=lambda: report(Progress(Stage.MAP, 2, len(names))),
        next_image_callback=on_image,
    )
    shutil.rmtree(sparse, ignore_errors=True)
    if not models:
        raise ReconstructionError(
            "no 3D model could be built: the photos share too few features to match "
            "(a blank or shiny surface, too little overlap, or too much motion blur). "
            "Collect photos with more texture in view, a few degrees apart"
        )
    best = max(models.values(), key=lambda m: m.num_reg_images())
    report(Progress(Stage.MAP, best.num_reg_images(), len(names)))
    return best, len(models)


def _has_fixed_intrinsics(database: Path) -> bool:
    db = pycolmap.Database.open(database)
    try:
        return bool(db.read_all_cameras()[0].model_name == "PINHOLE")
    finally:
        db.close()


def _swap_into_place(directory: Path, work: Path) -> None:
    final = directory / RECONSTRUCTION_DIR
    old = directory / _OLD_DIR
    shutil.rmtree(old, ignore_errors=True)
    if final.exists():
        final.rename(old)
    work.rename(final)
    shutil.rmtree(old, ignore_errors=True)
