"""The dataset collector: which tracked frames to keep, and keeping them.

`CollectionGate` is the pure decision, clocked from outside: at most one image per
period (1 s by default, the paper's 1 fps), only while the tracker is ok with a PSR at
or above the threshold, and only while enough of the target is inside the image.
`DatasetCollector` joins a gate to a crash-safe `CollectionWriter`: the control loop
starts it with a collection name and the target's label, offers it every tracked frame,
and stops it, which writes the COCO annotations.
"""

from __future__ import annotations

import asyncio
import functools
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TypedDict, Unpack

from sketchpilot.drone.api import CameraInfo, Frame, Telemetry
from sketchpilot.errors import CollectionError
from sketchpilot.geometry import BoxPx
from sketchpilot.sim.truth import GroundTruth
from sketchpilot.vision.tracker import TrackResult

from .camera import write_camera
from .coco import write_coco
from .sample import DatasetSample
from .store import CollectionWriter, check_collection_name, read_collection

log = logging.getLogger(__name__)

MIN_RATE_HZ = 0.2
MAX_RATE_HZ = 10.0


@dataclass(frozen=True, slots=True)
class CollectorParams:
    """How the collector keeps images.

    rate_hz: images kept per second, 0.2-10 (the paper collects at 1 fps, sec. 3).
    psr_threshold: the lowest tracker PSR whose frame is kept (with the tracker's `ok`).
    10 from the tracker benchmark (`bench/tracker.py`): it keeps 95% of the filter
    tracker's well-tracked frames (IoU >= 0.5) on real drone video and all of them on
    synthetic and simulator sequences. It does not reject a fully hidden target on its
    own (those frames score PSR 7-17 with the filter tracker; 15 would keep a quarter
    of them but drop a fifth of the good real frames): the tracker's `ok` has to.
    min_inside_fraction: the least part of the target's box that must lie inside the
    image, in (0, 1]: a target half out of frame makes a poor sample.
    jpeg_quality: 1-100 for cv2.imencode.

    Raises:
        ValueError: a value out of its range.
    """

    rate_hz: float = 1.0
    psr_threshold: float = 10.0
    min_inside_fraction: float = 0.5
    jpeg_quality: int = 95

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_hz) and MIN_RATE_HZ <= self.rate_hz <= MAX_RATE_HZ):
            raise ValueError(
                f"collection rate must be {MIN_RATE_HZ:g}-{MAX_RATE_HZ:g} images a second, "
                f"got {self.rate_hz:g}"
            )
        if not math.isfinite(self.psr_threshold) or self.psr_threshold < 0:
            raise ValueError(f"PSR threshold must be >= 0, got {self.psr_threshold:g}")
        if not 0.0 < self.min_inside_fraction <= 1.0:
            raise ValueError(
                f"min_inside_fraction must be in (0, 1], got {self.min_inside_fraction:g}"
            )
        if not 1 <= self.jpeg_quality <= 100:
            raise ValueError(f"JPEG quality must be in 1-100, got {self.jpeg_quality}")

    @property
    def period_s(self) -> float:
        return 1.0 / self.rate_hz


class CollectionGate:
    """Decides, frame by frame, whether to keep an image (pure; time is an argument)."""

    def __init__(self, params: CollectorParams) -> None:
        self.params = params
        self._next_due_s: float | None = None
        self._last_now_s: float | None = None

    def reset(self) -> None:
        """Forget the schedule: the next good frame is kept at once."""
        self._next_due_s = None
        self._last_now_s = None

    def decide(
        self, now_s: float, result: TrackResult, width_px: int, height_px: int
    ) -> BoxPx | None:
        """The box to save with this frame (clipped to the image), or None to skip it.

        Keeping a frame books the next one a period later, on a steady grid (and at
        least half a period after this one); after a pause longer than a period the grid
        restarts at the next kept frame.

        Raises:
            ValueError: now_s is not finite or goes backwards.
        """
        if not math.isfinite(now_s):
            raise ValueError(f"now_s must be finite, got {now_s}")
        if self._last_now_s is not None and now_s < self._last_now_s:
            raise ValueError(f"time went backwards: {now_s} after {self._last_now_s}")
        self._last_now_s = now_s
        if not result.ok or result.psr < self.params.psr_threshold:
            return None
        # Half a millisecond of slack: frame times that land on the grid are kept.
        if self._next_due_s is not None and now_s < self._next_due_s - 5e-4:
            return None
        box = result.box_px.clipped(width_px, height_px)
        if box is None or box.area < self.params.min_inside_fraction * result.box_px.area:
            return None
        period = self.params.period_s
        if self._next_due_s is None or now_s - self._next_due_s >= period:
            self._next_due_s = now_s + period
        else:
            # On the grid, but never two images closer than half a period: a frame kept
            # late on its slot must not be followed by a near-duplicate.
            self._next_due_s = max(self._next_due_s + period, now_s + period / 2)
        return box


class SampleContext(TypedDict, total=False):
    """What else is known about a frame: keyword arguments of `DatasetCollector.offer`.

    telemetry: the drone's newest telemetry. truth and target_name (simulator only): the
    ground truth of the frame and the tracked object's name in it, for the drone's pose
    and the target's bearing.
    """

    telemetry: Telemetry | None
    truth: GroundTruth | None
    target_name: str | None


@dataclass(frozen=True, slots=True)
class CollectorState:
    """The collector's own state: whether collecting, the collection, its label, the
    images kept and why it stopped, if it failed. (The page's `CollectionStatus`, in
    `control/loop.py`, is built from it by the flight.)"""

    active: bool
    name: str | None
    label: str | None
    count: int
    failure: str | None


def check_label(label: str) -> str:
    """`label` if it can name a target: one line of 1-100 characters.

    Raises:
        ValueError: it cannot.
    """
    if not label.strip() or "\n" in label or "\r" in label or len(label) > 100:
        raise ValueError("give the target a label (one line, 1-100 characters)")
    return label


class DatasetCollector:
    """Collects a dataset under ``data_dir/<collection>/`` while the loop offers frames."""

    def __init__(self, data_dir: Path, params: CollectorParams | None = None) -> None:
        self.data_dir = Path(data_dir)
        self.params = params or CollectorParams()
        self._gate = CollectionGate(self.params)
        self._writer: CollectionWriter | None = None
        self._name: str | None = None
        self._label: str | None = None
        self._failure: str | None = None
        self._count = 0

    @property
    def active(self) -> bool:
        return self._writer is not None

    @property
    def directory(self) -> Path | None:
        return None if self._name is None else self.data_dir / self._name

    def status(self) -> CollectorState:
        return CollectorState(self.active, self._name, self._label, self._count, self._failure)

    def start(self, name: str, label: str, camera: CameraInfo | None = None) -> None:
        """Start (or resume) collection `name` of the target called `label`.

        camera: the drone's camera, saved with the collection (camera.json) for 3D
        reconstruction; None leaves the collection without one.

        Raises:
            ValueError: a bad name or an empty label.
            CollectionError: already collecting, or the collection cannot be opened.
        """
        check_collection_name(name)
        check_label(label)
        if self._writer is not None:
            raise CollectionError(f"already collecting {self._name!r}: stop it first")
        writer = CollectionWriter(self.data_dir, name, jpeg_quality=self.params.jpeg_quality)
        if camera is not None:
            try:
                write_camera(writer.directory, camera)
            except CollectionError:
                writer.close()
                raise
        self._writer = writer
        self._name, self._label = name, label.strip()
        self._count = self._writer.count
        self._failure = None
        self._gate.reset()

    def decide(self, now_s: float, frame: Frame, result: TrackResult) -> BoxPx | None:
        """The gate's decision for this frame (None when not collecting)."""
        if self._writer is None:
            return None
        return self._gate.decide(now_s, result, frame.width_px, frame.height_px)

    def save(
        self, frame: Frame, box_px: BoxPx, result: TrackResult, **context: Unpack[SampleContext]
    ) -> DatasetSample:
        """Write a frame `decide` kept (blocking: run it in a thread from async code).

        On a failed write (a full disk) the collection stops and its images stay as
        they were.

        Raises:
            ValueError: target_name is not an object of truth.
            CollectionError: not collecting, or the write failed.
        """
        writer = self._writer
        if writer is None or self._label is None:
            raise CollectionError("not collecting: start a collection first")
        truth = context.get("truth")
        target_name = context.get("target_name")
        bearing = None
        if truth is not None and target_name is not None:
            try:
                bearing = truth.object(target_name).bearing_rad
            except KeyError as exc:
                raise ValueError(str(exc.args[0])) from None
        try:
            sample = writer.add(
                frame.image,
                box_px=box_px,
                psr=result.psr,
                capture_time_s=frame.time_s,
                frame_id=frame.frame_id,
                label=self._label,
                telemetry=context.get("telemetry"),
                truth_pose=None if truth is None else truth.pose,
                target_bearing_rad=bearing,
            )
        except CollectionError:
            if writer.failure is not None:  # a failed write, not a stop racing this save
                self._failure = writer.failure
                self._close_writer()
            raise
        self._count = writer.count
        return sample

    def offer(
        self, now_s: float, frame: Frame, result: TrackResult, **context: Unpack[SampleContext]
    ) -> DatasetSample | None:
        """`decide`, then `save` when kept. Returns the new sample, or None."""
        box = self.decide(now_s, frame, result)
        return None if box is None else self.save(frame, box, result, **context)

    async def offer_async(
        self, now_s: float, frame: Frame, result: TrackResult, **context: Unpack[SampleContext]
    ) -> DatasetSample | None:
        """`offer` with the write (JPEG encode and fsyncs) in a worker thread."""
        box = self.decide(now_s, frame, result)
        if box is None:
            return None
        return await asyncio.to_thread(functools.partial(self.save, frame, box, result, **context))

    def stop(self) -> Path | None:
        """Stop collecting and write annotations.json (COCO); returns the collection folder.

        Safe to call when not collecting. A COCO file that cannot be written (a full disk)
        is logged, not raised: `sketchpilot dataset export` can write it later.
        """
        directory = self.directory
        self._close_writer()
        if directory is not None and (directory / "samples.jsonl").exists():
            try:
                write_coco(read_collection(directory))
            except (OSError, CollectionError) as exc:
                log.error("could not write the COCO annotations of %s: %s", directory, exc)
        return directory

    def _close_writer(self) -> None:
        if self._writer is not None:
            self._writer.close()
            self._writer = None
