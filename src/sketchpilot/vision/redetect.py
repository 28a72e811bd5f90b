"""A learned re-detector: NanoTrack v2 (a small Siamese network) through OpenCV.

The correlation filter is fast but, once it has lost the target (an occlusion, a fast
jump, a pose change), it only finds it again if the target comes back to where it was
lost looking as it did. NanoTrack v2 (ONNX, Apache-2.0, shipped in
`sketchpilot/vision/models` with its licence) compares a template of the target with a
search region about four box sides wide and says where the target is and how sure it
is, at a cost of a few milliseconds a call, box size independent.

`NanoRedetector` keeps the first frame's template (it never learns from later frames,
so it cannot drift onto the background) and is *seated* on the last place the target
was seen: OpenCV's tracker searches about its own last position, so seating warps the
first frame so that the first box lands on the given box and initialises the network
on that, which gives the same template with the search centred where wanted. Between
seatings `search` follows whatever it finds, as NanoTrack does on its own.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from sketchpilot.geometry import BoxPx

_MODEL_PACKAGE = "sketchpilot.vision.models"
BACKBONE_FILE = "nanotrack_backbone_sim.onnx"
HEAD_FILE = "nanotrack_head_sim.onnx"


def model_paths() -> tuple[Path, Path]:
    """The shipped NanoTrack v2 backbone and head files.

    Raises:
        FileNotFoundError: the files are missing from the installed package.
    """
    folder = resources.files(_MODEL_PACKAGE)
    paths = (Path(str(folder / BACKBONE_FILE)), Path(str(folder / HEAD_FILE)))
    for path in paths:
        if not path.is_file():
            raise FileNotFoundError(f"the NanoTrack model file {path} is missing; reinstall")
    return paths


def nano_available() -> bool:
    """Whether this OpenCV build runs NanoTrack (opencv-contrib's `cv2.TrackerNano`)."""
    return hasattr(cv2, "TrackerNano")


def create_nano() -> cv2.Tracker:
    """A fresh `cv2.TrackerNano` on the shipped model files, on the CPU.

    Raises:
        RuntimeError: this OpenCV build has no TrackerNano.
        FileNotFoundError: the model files are missing.
    """
    if not nano_available():
        raise RuntimeError("this OpenCV build has no TrackerNano (needs opencv-contrib)")
    backbone, head = model_paths()
    params = cv2.TrackerNano.Params()
    params.backbone = str(backbone)
    params.neckhead = str(head)
    # OpenCV warns on each creation that its new graph engine ignores the target device
    # (the CPU, which is what is wanted): a line in every user's console for nothing.
    level = cv2.utils.logging.getLogLevel()
    cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_ERROR)
    try:
        return cv2.TrackerNano.create(params)
    finally:
        cv2.utils.logging.setLogLevel(level)


@dataclass(frozen=True, slots=True)
class Detection:
    """Where the re-detector saw the target: its box (frame pixels) and its score in [0, 1]."""

    box_px: BoxPx
    score: float


def _rect(box: BoxPx) -> tuple[int, int, int, int]:
    return (round(box.x), round(box.y), max(1, round(box.w)), max(1, round(box.h)))


class NanoRedetector:
    """NanoTrack v2 holding the first frame's template (see the module docstring).

    first_image: the BGR frame the target was selected on, (H, W, 3) uint8;
    first_box: the target's box on it.

    Raises:
        RuntimeError, FileNotFoundError: as `create_nano`.
    """

    __slots__ = ("_box0", "_image0", "_tracker")

    def __init__(self, first_image: npt.NDArray[np.uint8], first_box: BoxPx) -> None:
        self._tracker = create_nano()
        self._image0 = first_image.copy()
        self._box0 = first_box
        # Seated where the target was selected, it can follow it from the next frame on.
        self._tracker.init(self._image0, _rect(first_box))

    def seat(self, box_px: BoxPx) -> None:
        """Centre the next search on `box_px` (its size sets the search's scale)."""
        b0 = self._box0
        k = float(np.sqrt((box_px.w * box_px.h) / (b0.w * b0.h)))
        tx, ty = box_px.cx - k * b0.cx, box_px.cy - k * b0.cy
        matrix = np.array([[k, 0.0, tx], [0.0, k, ty]], np.float64)
        h, w = self._image0.shape[:2]
        moved = cv2.warpAffine(self._image0, matrix, (w, h), borderMode=cv2.BORDER_REPLICATE)
        seated = BoxPx.from_center(box_px.cx, box_px.cy, k * b0.w, k * b0.h)
        self._tracker.init(moved, _rect(seated))

    def search(self, image: npt.NDArray[np.uint8]) -> Detection | None:
        """Look for the target about the last seat (or the last find); None if not found."""
        try:
            found, rect = self._tracker.update(image)
        except cv2.error:
            return None
        if not found or rect[2] <= 0 or rect[3] <= 0:
            return None
        score = float(self._tracker.getTrackingScore())
        return Detection(BoxPx(*(float(v) for v in rect)), score)
