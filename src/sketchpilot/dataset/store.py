"""Crash-safe storage of a collection, and reading one back.

A collection is a folder ``DATA/<collection>/`` holding ``images/000001.jpg ...`` and
``samples.jsonl``, one `DatasetSample` per line. The order of writes makes it safe to
kill the process at any moment:

1. the JPEG is written to a hidden temporary name, fsync'd, and renamed into place
   (a rename is atomic: a reader sees the whole image or none), then the folder is
   fsync'd so the rename itself survives a power cut;
2. only then is its line appended to ``samples.jsonl`` in one write, and fsync'd.

So every line names a complete image, and at most one image (the one whose line was
being appended) is unlisted. Reopening a collection drops a torn last line, removes
temporary files and that unlisted image, and continues the numbering. A write that fails
(a full disk above all) undoes its own partial writes, so everything written before
stays, and stops the collection with `CollectionError`.
"""

from __future__ import annotations

import errno
import fcntl
import logging
import os
import re
import threading
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from sketchpilot.drone.api import Telemetry
from sketchpilot.errors import CollectionError
from sketchpilot.geometry import BoxPx, Pose

from .sample import DatasetSample, image_file_name, index_of_image_file

log = logging.getLogger(__name__)

SAMPLES_FILE = "samples.jsonl"
IMAGES_DIR = "images"
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,99}")
# Write failures that mean "no room left": a full disk, a full quota, or a file size
# limit (RLIMIT_FSIZE, with SIGXFSZ ignored).
_NO_SPACE = {
    errno.ENOSPC: "the disk is full",
    errno.EDQUOT: "the disk quota is used up",
    errno.EFBIG: "the file size limit is reached",
}


def check_collection_name(name: str) -> str:
    """`name` if it is a safe folder name (letters, digits, '.', '_', '-'; 1-100 chars).

    Raises:
        ValueError: anything else (path separators, leading dot, empty, too long).
    """
    if not _NAME.fullmatch(name):
        raise ValueError(
            f"collection name {name!r} must be 1-100 letters, digits, '.', '_' or '-', "
            "starting with a letter or digit"
        )
    return name


@dataclass(frozen=True, slots=True)
class Collection:
    """A collection as read from disk: its folder and its complete samples, in order."""

    directory: Path
    samples: tuple[DatasetSample, ...]
    torn_tail: bool = False

    @property
    def labels(self) -> tuple[str, ...]:
        """The distinct labels, sorted."""
        return tuple(sorted({s.label for s in self.samples}))

    def image_path(self, sample: DatasetSample) -> Path:
        return self.directory / sample.image_file


def _parse_samples(data: bytes, path: Path) -> tuple[list[DatasetSample], int, bool]:
    """The samples of a samples.jsonl's bytes, the length of the valid part, torn tail."""
    samples: list[DatasetSample] = []
    offset = 0
    while offset < len(data):
        end = data.find(b"\n", offset)
        if end < 0:
            # A line without its newline is an append cut short: not part of the data.
            return samples, offset, True
        line = data[offset:end]
        try:
            sample = DatasetSample.from_json_line(line)
        except ValueError as exc:
            lineno = len(samples) + 1
            raise CollectionError(f"{path}: line {lineno} is not a valid sample: {exc}") from None
        if samples and sample.index <= samples[-1].index:
            raise CollectionError(
                f"{path}: sample {sample.index} follows sample {samples[-1].index}: "
                "the index must increase"
            )
        samples.append(sample)
        offset = end + 1
    return samples, offset, False


def read_collection(directory: Path) -> Collection:
    """Read a collection (safe while another process is writing it).

    Raises:
        CollectionError: not a collection folder, or a line that is not a sample.
    """
    path = Path(directory) / SAMPLES_FILE
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise CollectionError(
            f"{directory} is not a sketchpilot collection (it has no {SAMPLES_FILE})"
        ) from None
    except OSError as exc:
        raise CollectionError(f"cannot read {path}: {exc.strerror}") from None
    samples, _, torn = _parse_samples(data, path)
    return Collection(Path(directory), tuple(samples), torn)


def _write_all(fd: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        written = os.write(fd, view)
        view = view[written:]


def encode_jpeg(image: npt.NDArray[np.uint8], quality: int) -> bytes:
    """A BGR (H, W, 3) uint8 image as JPEG bytes.

    Raises:
        ValueError: not a BGR uint8 image, or quality outside 1-100.
    """
    if not isinstance(image, np.ndarray) or image.dtype != np.uint8:
        raise ValueError("the image must be a uint8 numpy array")
    if image.ndim != 3 or image.shape[2] != 3 or image.shape[0] < 1 or image.shape[1] < 1:
        raise ValueError(f"the image must be (H, W, 3) BGR, got shape {image.shape}")
    if not 1 <= quality <= 100:
        raise ValueError(f"JPEG quality must be in 1-100, got {quality}")
    ok, buf = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("OpenCV could not encode the image as JPEG")
    return bytes(buf)


def write_atomic(path: Path, data: bytes) -> None:
    """Write a whole file under a temporary name, fsync it and rename it into place.

    Raises:
        CollectionError: the write failed (the old file, if any, is left as it was).
    """
    temp = path.with_name(f".{path.name}.tmp")
    try:
        with open(temp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(temp, path)
    except OSError as exc:
        temp.unlink(missing_ok=True)
        raise CollectionError(f"cannot write {path}: {exc.strerror or exc}") from None


class CollectionWriter:
    """Appends samples to ``root/<name>/``, crash-safe (see the module docstring).

    Opening an existing collection resumes it. One writer per collection at a time: a
    second one (in any process) is refused. `add` is thread-safe, so a caller may run it
    in a worker thread (it fsyncs, which can take milliseconds).

    Raises:
        ValueError: a bad collection name.
        CollectionError: the folder cannot be created or read, is not a collection, or
            is being written by another writer.
    """

    def __init__(self, root: Path, name: str, *, jpeg_quality: int = 95) -> None:
        check_collection_name(name)
        if not 1 <= jpeg_quality <= 100:
            raise ValueError(f"JPEG quality must be in 1-100, got {jpeg_quality}")
        self._quality = jpeg_quality
        self._lock = threading.Lock()
        self._failure: str | None = None
        self.directory = Path(root) / name
        self._images = self.directory / IMAGES_DIR
        try:
            self._images.mkdir(parents=True, exist_ok=True)
            self._fd = os.open(
                self.directory / SAMPLES_FILE, os.O_RDWR | os.O_CREAT | os.O_APPEND, 0o644
            )
        except OSError as exc:
            raise CollectionError(f"cannot open collection {self.directory}: {exc}") from None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(self._fd)
            raise CollectionError(
                f"collection {self.directory} is being written by another collector"
            ) from None
        self._dir_fd = -1
        try:
            # The folder entries of samples.jsonl and images/ must survive a power cut too.
            top = os.open(self.directory, os.O_RDONLY)
            try:
                os.fsync(top)
            finally:
                os.close(top)
            self._dir_fd = os.open(self._images, os.O_RDONLY)
            self._samples = self._recover()
        except BaseException as exc:
            os.close(self._fd)
            if self._dir_fd >= 0:
                os.close(self._dir_fd)
            if isinstance(exc, OSError):
                raise CollectionError(f"cannot resume collection {self.directory}: {exc}") from None
            raise
        self._closed = False

    def _recover(self) -> list[DatasetSample]:
        path = self.directory / SAMPLES_FILE
        with open(path, "rb") as f:
            data = f.read()
        samples, valid, torn = _parse_samples(data, path)
        if torn:
            log.warning("%s: dropping a torn last line (%d bytes)", path, len(data) - valid)
            os.ftruncate(self._fd, valid)
        last = samples[-1].index if samples else 0
        for entry in self._images.iterdir():
            index = index_of_image_file(f"{IMAGES_DIR}/{entry.name}")
            if entry.name.startswith(".") and entry.name.endswith(".tmp"):
                entry.unlink()
            elif index is not None and index > last:
                # Renamed into place, but killed before its line was appended.
                log.warning("%s: removing unlisted image %s", self.directory, entry.name)
                entry.unlink()
        os.fsync(self._dir_fd)
        return samples

    @property
    def samples(self) -> tuple[DatasetSample, ...]:
        """Every sample of the collection, those of earlier runs included."""
        with self._lock:
            return tuple(self._samples)

    @property
    def count(self) -> int:
        return len(self._samples)

    @property
    def next_index(self) -> int:
        return self._samples[-1].index + 1 if self._samples else 1

    @property
    def failure(self) -> str | None:
        """Why the collection stopped, or None while it can still be written."""
        return self._failure

    def add(
        self,
        image: npt.NDArray[np.uint8],
        *,
        box_px: BoxPx,
        psr: float,
        capture_time_s: float,
        frame_id: int,
        label: str,
        telemetry: Telemetry | None = None,
        truth_pose: Pose | None = None,
        target_bearing_rad: float | None = None,
    ) -> DatasetSample:
        """Save one image (BGR (H, W, 3) uint8, clean: no overlay) and its sample.

        Raises:
            ValueError: a bad image or annotation (nothing is written).
            CollectionError: the collection is closed or stopped, or the write failed
                (a full disk): nothing written before is lost, and the collection stops.
        """
        with self._lock:
            if self._closed:
                raise CollectionError(f"collection {self.directory} is closed")
            if self._failure is not None:
                raise CollectionError(self._failure)
            jpeg = encode_jpeg(image, self._quality)
            sample = DatasetSample(
                index=self.next_index,
                width_px=int(image.shape[1]),
                height_px=int(image.shape[0]),
                box_px=box_px,
                psr=psr,
                capture_time_s=capture_time_s,
                frame_id=frame_id,
                label=label,
                telemetry=telemetry,
                truth_pose=truth_pose,
                target_bearing_rad=target_bearing_rad,
            )
            self._store(sample, jpeg)
            self._samples.append(sample)
            return sample

    def _store(self, sample: DatasetSample, jpeg: bytes) -> None:
        final = self.directory / sample.image_file
        temp = final.with_name(f".{final.name}.tmp")
        line = sample.to_json_line()
        manifest_size = os.fstat(self._fd).st_size
        stage = "image"
        try:
            fd = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
            try:
                _write_all(fd, jpeg)
                os.fsync(fd)
            finally:
                os.close(fd)
            os.replace(temp, final)
            os.fsync(self._dir_fd)
            stage = f"{SAMPLES_FILE} line"
            _write_all(self._fd, line)
            os.fsync(self._fd)
        except OSError as exc:
            self._undo(temp, final, manifest_size)
            reason = _NO_SPACE.get(exc.errno or 0, f"{exc.strerror or exc}")
            self._failure = (
                f"collection stopped after {len(self._samples)} images: {reason} "
                f"(while writing the {stage} of sample {sample.index} in {self.directory}); "
                "every image saved before is intact"
            )
            raise CollectionError(self._failure) from exc

    def _undo(self, temp: Path, final: Path, manifest_size: int) -> None:
        # Removing and truncating free space, so they work on a full disk too.
        for path in (temp, final):
            try:
                path.unlink(missing_ok=True)
            except OSError as exc:
                log.error("cannot remove %s after a failed write: %s", path, exc)
        try:
            if os.fstat(self._fd).st_size > manifest_size:
                os.ftruncate(self._fd, manifest_size)
            os.fsync(self._fd)
        except OSError as exc:
            log.error("cannot restore %s after a failed write: %s", SAMPLES_FILE, exc)

    def close(self) -> None:
        """Release the collection (safe to call twice)."""
        with self._lock:
            if self._closed:
                return
            self._closed = True
            os.close(self._dir_fd)
            os.close(self._fd)

    def __enter__(self) -> CollectionWriter:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


__all__ = [
    "IMAGES_DIR",
    "SAMPLES_FILE",
    "Collection",
    "CollectionWriter",
    "check_collection_name",
    "encode_jpeg",
    "image_file_name",
    "read_collection",
    "write_atomic",
]
