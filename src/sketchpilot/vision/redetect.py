"""A learned re-detector for the default tracker, and NanoTrack v2 as OpenCV runs it.

The correlation filter is fast but, once it has lost the target (an occlusion, a fast
jump, a pose change), it only finds it again if the target comes back to where it was
lost looking as it did. NanoTrack v2 (`sketchpilot.vision.siamese`) compares a
template of the target with a search region about four box sides wide and says where
the target is and how sure it is, at a cost of a few milliseconds a call, box size
independent. `NanoRedetector` keeps the first frame's template (it never learns from
later frames, so it cannot drift onto the background) and is *seated* on the last place
the target was seen; between seatings `search` follows whatever it finds.

`create_nano` builds OpenCV's own NanoTrack (`cv2.TrackerNano`) on the same model
files: the benchmark's rival, and a check by others of sketchpilot's reading of the
network.
"""

from __future__ import annotations

import cv2
import numpy as np
import numpy.typing as npt

from sketchpilot.geometry import BoxPx
from sketchpilot.vision.siamese import Detection, SiameseTracker, model_paths

__all__ = ["Detection", "NanoRedetector", "create_nano", "model_paths", "nano_available"]


def nano_available() -> bool:
    """Whether this OpenCV build has its own NanoTrack (opencv-contrib's `cv2.TrackerNano`)."""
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


class NanoRedetector:
    """NanoTrack v2 holding the first frame's template (see the module docstring).

    first_image: the BGR frame the target was selected on, (H, W, 3) uint8;
    first_box: the target's box on it.

    Raises:
        RuntimeError, FileNotFoundError: as `sketchpilot.vision.siamese.network`.
    """

    __slots__ = ("_net",)

    def __init__(self, first_image: npt.NDArray[np.uint8], first_box: BoxPx) -> None:
        self._net = SiameseTracker(first_image, first_box)

    def seat(self, box_px: BoxPx) -> None:
        """Centre the next search on `box_px` (its size sets the search's scale)."""
        self._net.seat(box_px)

    def search(self, image: npt.NDArray[np.uint8]) -> Detection | None:
        """Look for the target about the last seat (or the last find)."""
        return self._net.search(image)
