"""NanoTrack v2 run by sketchpilot itself: the network through ONNX Runtime, the rest here.

NanoTrack v2 (a small Siamese tracker, ONNX, Apache-2.0, shipped in
`sketchpilot/vision/models`) has two parts: a backbone that turns an image patch into
features (a 127 px template of the target into 8 x 8 cells, a 255 px search region
about twice as wide into 16 x 16) and a head that compares the two and gives, for each
of the 16 x 16 search cells, a score (target here or not) and the distances from the
cell to the four sides of the target's box. The shipped files are edited to take a
search of any size (`search_px`, 16 px a cell: 223 px gives 14 x 14 cells), and hold
backbone and head joined in a third file that each search runs in one call
(scripts/nanotrack_any_size.py in sketchpilot's source; no weight changed).

OpenCV's `cv2.TrackerNano` runs the same files, but through OpenCV's own network
engine, about 1.8 times slower here for the search's backbone (bench/tracker.py); and
it can only be aimed at a new place by initialising it again, which runs the template
through the backbone each time. Here the template is made once, from the frame the
target was selected on (it never learns from later frames, so it cannot drift onto the
background), and `seat` only moves where the next search looks.

Between searches the tracker follows its own finds as NanoTrack does: the find's
score, lowered where its size or shape changed much from the last (`penalty_k`), plus
a cosine window that prefers the search's centre (`window_influence`), picks the
cell, and the box's size moves towards the find's at a rate that grows with its score
(`size_rate`). These are the published NanoTrack settings; a smaller search keeps
NanoTrack's window over the same pixels (its 16 cells' window, where the fewer cells lie).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path

import cv2
import numpy as np
import numpy.typing as npt

from sketchpilot.geometry import BoxPx

_MODEL_PACKAGE = "sketchpilot.vision.models"
BACKBONE_FILE = "nanotrack_backbone_sim.onnx"
HEAD_FILE = "nanotrack_head_sim.onnx"
SEARCH_FILE = "nanotrack_search_sim.onnx"

Floats = npt.NDArray[np.float64]

TEMPLATE_PX = 127
SEARCH_PX = 255
STRIDE = 16


@dataclass(frozen=True, slots=True)
class SiameseParams:
    """NanoTrack's published tracking settings.

    context: how much context around the box the template holds (the patch's side is
        the geometric mean of the box's sides each grown by `context` times their sum).
    penalty_k: how strongly a change of size or aspect lowers a cell's score.
    window_influence: the weight of the cosine window that prefers the search centre.
    size_rate: how fast the box's size follows the find's (times the find's score).
    min_side_px: the smallest box side it keeps (or the first box's side, if smaller:
        a target selected smaller is not blown up to it).
    search_px: the search region's side in network pixels (NanoTrack: 255, 16 cells;
        each 16 px less is a cell less a side, and costs about an eighth less).

    Raises:
        ValueError: a search_px that is not 16 k - 1 px between 143 and 255.
    """

    context: float = 0.5
    penalty_k: float = 0.15
    window_influence: float = 0.455
    size_rate: float = 0.37
    min_side_px: float = 10.0
    search_px: int = SEARCH_PX

    def __post_init__(self) -> None:
        side = self.search_px
        if isinstance(side, bool) or not isinstance(side, int) or side % STRIDE != STRIDE - 1:
            raise ValueError(f"search_px must be 16 k - 1 px, got {side!r}")
        if not TEMPLATE_PX < side <= SEARCH_PX:
            raise ValueError(f"search_px must be in ({TEMPLATE_PX}, {SEARCH_PX}], got {side}")


@dataclass(frozen=True, slots=True)
class Detection:
    """Where the network saw the target: its box (frame pixels) and its score in [0, 1]."""

    box_px: BoxPx
    score: float


def _shipped(name: str) -> Path:
    path = Path(str(resources.files(_MODEL_PACKAGE) / name))
    if not path.is_file():
        raise FileNotFoundError(f"the NanoTrack model file {path} is missing; reinstall")
    return path


def model_paths() -> tuple[Path, Path]:
    """The shipped NanoTrack v2 backbone and head files (as `cv2.TrackerNano` takes them).

    Raises:
        FileNotFoundError: the files are missing from the installed package.
    """
    return _shipped(BACKBONE_FILE), _shipped(HEAD_FILE)


def search_model_path() -> Path:
    """The shipped file with backbone and head joined, which a search runs.

    Raises:
        FileNotFoundError: the file is missing from the installed package.
    """
    return _shipped(SEARCH_FILE)


def runtime_available() -> bool:
    """Whether ONNX Runtime, which runs the network, is installed."""
    try:
        import onnxruntime  # noqa: F401
    except ImportError:
        return False
    return True


class _Network:
    """The model files loaded once per process: the template through the backbone (one
    at a time, a lock), each search through the joined file."""

    def __init__(self) -> None:
        import onnxruntime as ort

        backbone, _ = model_paths()
        options = ort.SessionOptions()
        # One thread, as the rest of the tracker: the other core flies the drone.
        options.intra_op_num_threads = 1
        options.inter_op_num_threads = 1
        options.log_severity_level = 3
        cpu = ["CPUExecutionProvider"]
        self._search = ort.InferenceSession(str(search_model_path()), options, providers=cpu)
        self._search_inputs = [i.name for i in self._search.get_inputs()]
        # OpenCV's engine takes the template's 127 px through the backbone (once per
        # target, so its speed does not matter).
        self._template_net = cv2.dnn.readNetFromONNX(str(backbone))
        self._lock = threading.Lock()

    def template(self, patch: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
        with self._lock:
            self._template_net.setInput(patch)
            out = self._template_net.forward()
        return np.ascontiguousarray(out, dtype=np.float32)

    def search(
        self, template: npt.NDArray[np.float32], patch: npt.NDArray[np.float32]
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        patch_name, template_name = self._search_inputs
        cls, loc = self._search.run(None, {patch_name: patch, template_name: template})
        return cls[0], loc[0]


@cache
def network() -> _Network:
    """The shared network (loaded on first use).

    Raises:
        RuntimeError: ONNX Runtime is not installed.
        FileNotFoundError: the model files are missing.
    """
    if not runtime_available():
        raise RuntimeError("the learned tracker needs ONNX Runtime (pip install onnxruntime)")
    return _Network()


Fill = tuple[float, float, float]


def _fill(image: npt.NDArray[np.uint8]) -> Fill:
    """The frame's mean colour, which pads a patch hanging over its edge."""
    b, g, r, _ = cv2.mean(image)
    return (float(b), float(g), float(r))


def _patch(
    image: npt.NDArray[np.uint8], cx: float, cy: float, side: float, out_px: int
) -> npt.NDArray[np.float32]:
    """The square of `side` frame pixels about (cx, cy) resized to `out_px`, as the
    network's input (1, 3, out_px, out_px), padded past the frame's edge with the
    frame's mean colour."""
    frame_h, frame_w = image.shape[:2]
    half = side / 2.0
    # (a pixel to spare: the interpolation at the square's edge reads one past it)
    inside = half + 1 <= cx <= frame_w - half - 1 and half + 1 <= cy <= frame_h - half - 1
    fill = (0.0, 0.0, 0.0) if inside else _fill(image)
    k = out_px / side
    # Continuous coordinates (pixel i spans [i, i + 1)); OpenCV centres pixel i on i.
    c = (out_px - 1) / 2.0
    matrix = np.array([[k, 0.0, c - k * (cx - 0.5)], [0.0, k, c - k * (cy - 0.5)]], np.float64)
    patch = cv2.warpAffine(
        image,
        matrix,
        (out_px, out_px),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=fill,
    )
    # (1, 3, out_px, out_px) float, as cv2.dnn.blobFromImage gives it, at a fraction of
    # its cost (a channel at a time: faster than numpy's transpose and cast together).
    out = np.empty((1, 3, out_px, out_px), np.float32)
    for index, channel in enumerate(cv2.split(patch)):
        out[0, index] = channel
    return out


def _padded_side(w: Floats, h: Floats, context: float) -> Floats:
    """The side of the square patch about a w x h box with its context."""
    pad = context * (w + h)
    return np.sqrt((w + pad) * (h + pad))


def _padded_side_px(w: float, h: float, context: float) -> float:
    """As `_padded_side`, for one box."""
    pad = context * (w + h)
    return math.sqrt((w + pad) * (h + pad))


def _change(ratio: Floats) -> Floats:
    return np.maximum(ratio, 1.0 / ratio)


@cache
def _cells(search_px: int) -> tuple[Floats, Floats, Floats]:
    """Where each search cell looks, search pixels from the search's centre (x, y),
    and the cosine window over the cells, for a search of `search_px` (cells raveled).
    Cell k lies 16 k - (search_px + 1) / 2 px from the centre: NanoTrack's cells at
    255 px, (k - 8) 16."""
    cells = (search_px + 1) // STRIDE
    offsets = np.arange(cells) * float(STRIDE) - (search_px + 1) / 2.0
    grid_x, grid_y = np.meshgrid(offsets, offsets)
    # NanoTrack's window over its 16 cells (np.hanning), as a function of the offset,
    # so that a smaller search holds the target to the same motion in pixels.
    full = (SEARCH_PX + 1) // STRIDE
    at = (offsets + (SEARCH_PX + 1) / 2.0) / STRIDE
    side = 0.5 - 0.5 * np.cos(2.0 * np.pi * at / (full - 1))
    window = np.outer(side, side).ravel()
    return grid_x.ravel(), grid_y.ravel(), window


class SiameseTracker:
    """NanoTrack v2 holding the first frame's template (see the module docstring).

    first_image: the BGR frame the target was selected on, (H, W, 3) uint8;
    first_box: the target's box on it.

    Raises:
        RuntimeError, FileNotFoundError: as `network`.
    """

    __slots__ = ("_floor", "_h", "_template", "_w", "_x", "_y", "params")

    def __init__(
        self,
        first_image: npt.NDArray[np.uint8],
        first_box: BoxPx,
        params: SiameseParams | None = None,
    ) -> None:
        self.params = SiameseParams() if params is None else params
        net = network()
        self._x, self._y, self._w, self._h = 0.0, 0.0, 1.0, 1.0
        self.seat(first_box)
        # The smallest sides kept, (w, h).
        self._floor = (min(self.params.min_side_px, self._w), min(self.params.min_side_px, self._h))
        side = _padded_side_px(self._w, self._h, self.params.context)
        patch = _patch(first_image, self._x, self._y, side, TEMPLATE_PX)
        self._template = net.template(patch)

    @property
    def template_features(self) -> npt.NDArray[np.float32]:
        """The template's features, from the first frame (kept, never re-learnt)."""
        return self._template

    @property
    def box_px(self) -> BoxPx:
        """Where the next search is centred, and the size it expects."""
        return BoxPx.from_center(self._x, self._y, self._w, self._h)

    def seat(self, box_px: BoxPx) -> None:
        """Centre the next search on `box_px` (its size sets the search's scale)."""
        self._x, self._y = box_px.cx, box_px.cy
        self._w, self._h = max(box_px.w, 1.0), max(box_px.h, 1.0)

    def search(self, image: npt.NDArray[np.uint8]) -> Detection:
        """Look for the target about the last seat (or the last find) and follow it."""
        p = self.params
        frame_h, frame_w = image.shape[:2]
        side_z = _padded_side_px(self._w, self._h, p.context)
        scale = TEMPLATE_PX / side_z  # search pixels per frame pixel
        search_px = p.search_px
        patch = _patch(image, self._x, self._y, side_z * search_px / TEMPLATE_PX, search_px)
        cls, loc = network().search(self._template, patch)
        cell_x, cell_y, window = _cells(search_px)
        logits = cls.reshape(2, -1).astype(np.float64)
        score = 1.0 / (1.0 + np.exp(logits[0] - logits[1]))
        left, top, right, bottom = loc.reshape(4, -1).astype(np.float64)
        # Each cell's box, search pixels from the search's centre.
        cx = cell_x + (right - left) / 2.0
        cy = cell_y + (bottom - top) / 2.0
        w = np.maximum(left + right, 1e-3)
        h = np.maximum(top + bottom, 1e-3)
        was_w, was_h = self._w * scale, self._h * scale
        size_change = _change(
            _padded_side(w, h, p.context) / _padded_side_px(was_w, was_h, p.context)
        )
        shape_change = _change((was_w / was_h) / (w / h))
        penalty = np.exp(-(shape_change * size_change - 1.0) * p.penalty_k)
        ranked = penalty * score * (1.0 - p.window_influence) + window * p.window_influence
        best = int(np.argmax(ranked))
        rate = float(penalty[best] * score[best] * p.size_rate)
        new_w = self._w * (1.0 - rate) + float(w[best]) / scale * rate
        new_h = self._h * (1.0 - rate) + float(h[best]) / scale * rate
        self._x = min(max(self._x + float(cx[best]) / scale, 0.0), float(frame_w))
        self._y = min(max(self._y + float(cy[best]) / scale, 0.0), float(frame_h))
        self._w = min(max(new_w, self._floor[0]), float(frame_w))
        self._h = min(max(new_h, self._floor[1]), float(frame_h))
        return Detection(self.box_px, float(score[best]))
