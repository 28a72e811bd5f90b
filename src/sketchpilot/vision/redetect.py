"""NanoTrack v2 as OpenCV runs it (`cv2.TrackerNano`) on the model files sketchpilot ships.

The benchmark's rival, and a check by others of sketchpilot's own reading of the
network (`sketchpilot.vision.siamese`, which the filter tracker's re-detector and the
learned tracker use).
"""

from __future__ import annotations

import cv2

from sketchpilot.vision.siamese import model_paths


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
