"""What the filter tracker reads a frame through (`Views`) and finds in it (`Candidate`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from sketchpilot.vision.image import FramePyramid, to_bgr, to_grey

FloatArray = npt.NDArray[np.float32]


@dataclass(frozen=True, slots=True, eq=False)
class Candidate:
    """A window searched: the peak found (image pixels), its checks, what it was cut from."""

    cx: float
    cy: float
    psr: float
    similarity: float
    features: FloatArray
    pixels: npt.NDArray[np.uint8]
    shift_cells: tuple[float, float]
    likelihood: FloatArray | None = None


class Views:
    """One frame as the tracker reads it: one pyramid, BGR when the colour model is on."""

    __slots__ = ("colour", "grey", "image")

    def __init__(self, image: npt.NDArray[np.uint8], colour: bool) -> None:
        # Grey windows are cut from the BGR pyramid and converted one by one.
        self.grey = FramePyramid(to_bgr(image) if colour else to_grey(image))
        self.colour = self.grey
        self.image = image

    @property
    def colour_image(self) -> npt.NDArray[np.uint8]:
        """The frame as BGR, for the re-detector."""
        return to_bgr(self.image)


def unit(x: FloatArray) -> FloatArray:
    """x flattened, less its mean, scaled to unit length (all zeros stays zeros)."""
    v = x.ravel() - x.mean()
    norm = float(np.sqrt(np.dot(v, v)))
    out: FloatArray = (v / norm if norm > 0 else v).astype(np.float32)
    return out
