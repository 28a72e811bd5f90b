"""MOSSE: the adaptive correlation filter of Bolme, Beveridge, Draper and Lui (CVPR 2010).

The filter H is learnt in the Fourier domain so that correlating it with the training
windows f_i gives outputs close to the desired outputs g_i (compact Gaussians on the
target's centre). Closed form, element-wise (the paper's eq. 10):

    H* = sum_i G_i . conj(F_i) / sum_i F_i . conj(F_i)

and its running form (eqs. 11-13), with learning rate eta:

    H*_t = A_t / B_t
    A_t = eta G_t . conj(F_t) + (1 - eta) A_{t-1}
    B_t = eta F_t . conj(F_t) + (1 - eta) B_{t-1}

The response to a new window is G' = F' . H*; its peak is the target's new position
and its peak-to-sidelobe ratio (PSR) is the confidence.

`CorrelationFilter` holds that maths for windows of one or more feature channels (the
channels share the denominator, as multi-channel correlation filters do);
`MosseTracker` is the paper's tracker built on it, and the improved filter tracker in
`sketchpilot.vision.default` reuses the same pieces.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt

from sketchpilot.geometry import BoxPx
from sketchpilot.vision.image import FramePyramid, box_in_frame, check_frame_size, to_grey
from sketchpilot.vision.tracker import TrackResult, check_tracker_args

FloatArray = npt.NDArray[np.float32]
ComplexArray = npt.NDArray[np.complex64]


@dataclass(frozen=True, slots=True)
class MosseParams:
    """The paper's MOSSE (Bolme et al. 2010); defaults are the paper's values.

    learning_rate: eta of eqs. 11-12, 0.125 ("adapt quickly ... while maintaining a
        robust filter", sec. 3.3).
    sigma_px: the desired output's Gaussian sigma, 2.0 px (sec. 3.1).
    n_init_warps: training windows for the first filter, 8 small random affine
        perturbations of the first window (sec. 3.2).
    warp_rotation_rad, warp_distortion: the size of those perturbations (uniform in
        +-value; the paper gives none, these are the OpenCV MOSSE sample's).
    psr_threshold: below it the target is reported lost and the filter neither moves
        nor learns, 7.0 (sec. 3.4: "when PSR drops to around 7.0 ... tracking has
        failed").
    psr_exclude_px: side of the window around the peak left out of the sidelobe, 11
        (sec. 3.4).
    epsilon: regularisation added to the denominator (sec. 3.2), 1e-5.
    min_window_px: the smallest window side; the paper's window is the box itself,
        and a side under this grows to it so that the sidelobe exists (a documented
        departure for boxes smaller than 16 px).
    """

    learning_rate: float = 0.125
    sigma_px: float = 2.0
    n_init_warps: int = 8
    warp_rotation_rad: float = 0.1
    warp_distortion: float = 0.1
    psr_threshold: float = 7.0
    psr_exclude_px: int = 11
    epsilon: float = 1e-5
    min_window_px: int = 16

    def __post_init__(self) -> None:
        if not 0.0 < self.learning_rate <= 1.0:
            raise ValueError(f"learning_rate must be in (0, 1], got {self.learning_rate}")
        if not self.sigma_px > 0:
            raise ValueError(f"sigma_px must be > 0, got {self.sigma_px}")
        if self.n_init_warps < 1:
            raise ValueError(f"n_init_warps must be >= 1, got {self.n_init_warps}")
        if not 0.0 <= self.warp_rotation_rad < math.pi / 2:
            raise ValueError(
                f"warp_rotation_rad must be in [0, pi/2), got {self.warp_rotation_rad}"
            )
        if not 0.0 <= self.warp_distortion < 0.5:
            raise ValueError(f"warp_distortion must be in [0, 0.5), got {self.warp_distortion}")
        if not self.psr_threshold >= 0:
            raise ValueError(f"psr_threshold must be >= 0, got {self.psr_threshold}")
        if self.psr_exclude_px < 1 or self.psr_exclude_px % 2 == 0:
            raise ValueError(f"psr_exclude_px must be odd and >= 1, got {self.psr_exclude_px}")
        if not self.epsilon > 0:
            raise ValueError(f"epsilon must be > 0, got {self.epsilon}")
        if self.min_window_px < self.psr_exclude_px + 2:
            raise ValueError(
                f"min_window_px must exceed psr_exclude_px + 1 so a sidelobe remains, "
                f"got {self.min_window_px}"
            )


def hann_window(height: int, width: int) -> FloatArray:
    """The cosine (Hann) window, (height, width) float32, 0 at the edges, 1 mid-way."""
    if height < 1 or width < 1:
        raise ValueError(f"window size must be positive, got {height}x{width}")
    wy = np.hanning(height + 2)[1:-1] if height > 1 else np.ones(1)
    wx = np.hanning(width + 2)[1:-1] if width > 1 else np.ones(1)
    return np.outer(wy, wx).astype(np.float32)


def preprocess(
    patch: npt.NDArray[np.floating], window: FloatArray, *, log: bool = True
) -> FloatArray:
    """The paper's preprocessing (sec. 3.1): log(x + 1), mean 0 and norm 1, cosine window.

    patch: (h, w) pixel values >= 0; window: (h, w), as from `hann_window`.
    A flat patch (no texture at all) comes out as zeros.

    Raises:
        ValueError: the shapes differ.
    """
    if patch.shape != window.shape:
        raise ValueError(f"patch {patch.shape} and window {window.shape} differ in shape")
    # (in place on one float32 copy: each step rounds as it would on a new array)
    x: FloatArray = np.log1p(patch, dtype=np.float32) if log else patch.astype(np.float32)
    x -= x.mean()
    norm = float(np.sqrt(np.sum(x * x)))
    if norm > 0:
        x /= norm
    x *= window
    return x


def gaussian_peak(height: int, width: int, sigma_px: float) -> FloatArray:
    """The desired output g: a Gaussian of peak 1 at (width // 2, height // 2), (h, w)."""
    ys = np.arange(height, dtype=np.float32) - height // 2
    xs = np.arange(width, dtype=np.float32) - width // 2
    g = np.exp(-(ys[:, None] ** 2 + xs[None, :] ** 2) / (2.0 * sigma_px**2))
    out: FloatArray = g.astype(np.float32)
    return out


def psr(response: FloatArray, exclude_px: int = 11) -> float:
    """Peak-to-sidelobe ratio (sec. 3.4): (peak - mean_sl) / std_sl.

    The sidelobe is every value except the exclude_px x exclude_px window around the
    peak (cut circularly, since the correlation is). A flat sidelobe gives 0.

    Raises:
        ValueError: the response is not 2-D, or no more than 1 value is left in the
            sidelobe.
    """
    if response.ndim != 2:
        raise ValueError(f"the response must be 2-D, got shape {response.shape}")
    h, w = response.shape
    iy, ix = divmod(int(np.argmax(response)), w)
    half = exclude_px // 2
    # (a window wider than the response covers each row or column once)
    rows = np.arange(iy - half, iy + half + 1) % h if exclude_px < h else np.arange(h)
    cols = np.arange(ix - half, ix + half + 1) % w if exclude_px < w else np.arange(w)
    # Sums over the whole response less those over the peak's window: the same
    # statistics as masking the window out, at a fraction of the cost.
    values = response.astype(np.float64, copy=False)
    peak_window = values[np.ix_(rows, cols)]
    n = values.size - peak_window.size
    if n < 2:
        raise ValueError(
            f"a {h}x{w} response leaves no sidelobe outside a {exclude_px}x{exclude_px} peak"
        )
    total = float(values.sum()) - float(peak_window.sum())
    squares = float(np.sum(values * values)) - float(np.sum(peak_window * peak_window))
    mean = total / n
    variance = squares / n - mean * mean
    if not variance > 1e-20 * max(1.0, mean * mean) or not math.isfinite(variance):
        return 0.0
    return float((float(values[iy, ix]) - mean) / math.sqrt(variance))


def random_affine(
    rng: np.random.Generator, rotation_rad: float, distortion: float
) -> npt.NDArray[np.float64]:
    """A small random 2x2 linear map: a rotation in +-rotation_rad plus +-distortion noise."""
    angle = rng.uniform(-rotation_rad, rotation_rad)
    c, s = math.cos(angle), math.sin(angle)
    linear = np.array([[c, -s], [s, c]]) + rng.uniform(-distortion, distortion, size=(2, 2))
    return linear


def warp_about_centre(patch: FloatArray, linear: npt.NDArray[np.float64]) -> FloatArray:
    """`patch` warped by the 2x2 map `linear` about pixel (w // 2, h // 2), edges reflected."""
    h, w = patch.shape
    centre = np.array([w // 2, h // 2], dtype=np.float64)
    offset = centre - linear @ centre
    matrix = np.hstack([linear, offset[:, None]])
    warped = cv2.warpAffine(patch, matrix, (w, h), borderMode=cv2.BORDER_REFLECT)
    return warped.astype(np.float32)


def fft2(features: FloatArray) -> ComplexArray:
    """The 2-D DFT of each channel of (C, h, w) float32 features, (C, h, w) complex64."""
    # OpenCV's DFT is 2-4x faster than numpy's on these small windows.
    out = np.empty(features.shape, np.complex64)
    for c in range(features.shape[0]):
        out[c] = cv2.dft(features[c], flags=cv2.DFT_COMPLEX_OUTPUT).view(np.complex64)[..., 0]
    return out


def ifft2_real(spectrum: ComplexArray) -> FloatArray:
    """The real part of the inverse 2-D DFT of a (h, w) complex64 spectrum, (h, w) float32."""
    pairs = np.ascontiguousarray(spectrum, np.complex64)[..., None].view(np.float32)
    out: FloatArray = np.asarray(
        cv2.idft(pairs, flags=cv2.DFT_REAL_OUTPUT | cv2.DFT_SCALE), np.float32
    )
    return out


class CorrelationFilter:
    """A MOSSE filter over windows of C feature channels, (C, h, w) float32.

    The channels share one denominator: H*_c = A_c / (sum_c B_c + epsilon), the
    multi-channel form of eq. 10. With C = 1 it is the paper's filter.
    """

    __slots__ = ("_A", "_B", "_G", "_freq_x", "_freq_y", "epsilon", "shape")

    def __init__(self, target: FloatArray, epsilon: float) -> None:
        if target.ndim != 2:
            raise ValueError(f"the desired output must be 2-D, got shape {target.shape}")
        self.shape: tuple[int, int] = (int(target.shape[0]), int(target.shape[1]))
        self.epsilon = epsilon
        self._G: ComplexArray = fft2(target.astype(np.float32)[None])[0]
        # Frequencies in cycles per cell, for moving g by a phase ramp (`update`).
        self._freq_y = np.fft.fftfreq(self.shape[0])[:, None]
        self._freq_x = np.fft.fftfreq(self.shape[1])[None, :]
        self._A: ComplexArray | None = None
        self._B: FloatArray | None = None

    def spectrum(self, features: FloatArray) -> ComplexArray:
        """A (C, h, w) window's 2-D DFT, for `respond_spectrum` and `update_spectrum`
        (a window the filter responds to and learns is transformed once); ValueError
        for a window of another shape."""
        if features.ndim != 3 or features.shape[1:] != self.shape:
            raise ValueError(
                f"features must be (C, {self.shape[0]}, {self.shape[1]}), got {features.shape}"
            )
        return fft2(features.astype(np.float32, copy=False))

    def _terms(
        self, F: ComplexArray, shift_cells: tuple[float, float] = (0.0, 0.0)
    ) -> tuple[ComplexArray, FloatArray]:
        G = self._G
        dx, dy = shift_cells
        if dx or dy:
            # g peaked (dx, dy) cells off the middle: the same Gaussian, phase-shifted.
            ramp = np.exp(-2j * np.pi * (self._freq_x * dx + self._freq_y * dy))
            G = (G * ramp).astype(np.complex64)
        A: ComplexArray = G[None, :, :] * np.conj(F)
        B: FloatArray = np.sum(F.real**2 + F.imag**2, axis=0, dtype=np.float32)
        return A, B

    @property
    def n_channels(self) -> int:
        """The number of feature channels it was fitted on (0 before `fit`)."""
        return 0 if self._A is None else int(self._A.shape[0])

    def fit(self, training: Sequence[FloatArray]) -> None:
        """The closed-form filter (eq. 10) over a training set of (C, h, w) windows."""
        if not training:
            raise ValueError("the training set is empty")
        A_sum: ComplexArray | None = None
        B_sum: FloatArray | None = None
        for features in training:
            A, B = self._terms(self.spectrum(features))
            A_sum = A if A_sum is None else A_sum + A
            B_sum = B if B_sum is None else B_sum + B
        self._A, self._B = A_sum, B_sum

    def update(
        self, features: FloatArray, rate: float, shift_cells: tuple[float, float] = (0.0, 0.0)
    ) -> None:
        """One running update (eqs. 11-12) with learning rate `rate`.

        shift_cells: where the target is in this window, (dx, dy) cells from its middle.
        Training on the window the target was found in, with g moved onto the target,
        teaches the filter the same as a new window centred on it (the correlation
        does not care where the pair sits) and saves cutting and transforming one.
        """
        self.update_spectrum(self.spectrum(features), rate, shift_cells)

    def update_spectrum(
        self, F: ComplexArray, rate: float, shift_cells: tuple[float, float] = (0.0, 0.0)
    ) -> None:
        """As `update`, from the window's `spectrum`."""
        if self._A is None or self._B is None:
            raise ValueError("fit the filter before updating it")
        A, B = self._terms(F, shift_cells)
        self._A = rate * A + (1.0 - rate) * self._A
        self._B = rate * B + (1.0 - rate) * self._B

    def respond(self, features: FloatArray) -> FloatArray:
        """The correlation output for one (C, h, w) window, (h, w) float32."""
        return self.respond_spectrum(self.spectrum(features))

    def respond_spectrum(self, F: ComplexArray) -> FloatArray:
        """As `respond`, from the window's `spectrum`."""
        if self._A is None or self._B is None:
            raise ValueError("fit the filter before using it")
        if F.shape[0] != self._A.shape[0]:
            raise ValueError(
                f"{F.shape[0]} feature channels for a {self._A.shape[0]}-channel filter"
            )
        numerator = F[0] * self._A[0] if F.shape[0] == 1 else np.sum(F * self._A, axis=0)
        return ifft2_real(numerator / (self._B + self.epsilon))


def _window_side(side_px: float, min_px: int) -> int:
    return int(cv2.getOptimalDFTSize(max(min_px, math.ceil(side_px))))


class MosseTracker:
    """The paper's MOSSE tracker: grey pixels, the window is the box, integer peak.

    Construct with the params and a numpy Generator (for the initial warps), then
    `init(frame, box_px)` and `update(frame)`. A box partly outside the first frame
    is clipped to it; the window follows the target over the frame's edge (the edge
    pixels repeat). The box size never changes (the paper has no scale estimation).
    """

    def __init__(self, params: MosseParams, rng: np.random.Generator) -> None:
        check_tracker_args(params, MosseParams, rng)
        self.params = params
        self._rng = rng
        self._filter: CorrelationFilter | None = None
        self._window: FloatArray | None = None
        self._box: BoxPx | None = None
        self._frame_shape: tuple[int, int] = (0, 0)

    def _features(self, pyramid: FramePyramid, cx: float, cy: float) -> FloatArray:
        assert self._filter is not None and self._window is not None
        h, w = self._filter.shape
        patch = pyramid.window(cx, cy, w, h, 1.0)
        return preprocess(patch, self._window)[None, :, :]

    def _pyramid(self, image: npt.NDArray[np.uint8]) -> FramePyramid:
        pyramid = FramePyramid(to_grey(image))
        if self._box is not None:
            check_frame_size(pyramid, self._frame_shape)
        return pyramid

    def init(self, image: npt.NDArray[np.uint8], box_px: BoxPx) -> TrackResult:
        """Learn the first filter from the box on this frame.

        Raises:
            ValueError: a malformed frame or box.
            CommandRejected: the box is not inside the frame.
        """
        self._box = None
        pyramid = self._pyramid(image)
        box = box_in_frame(box_px, pyramid.width_px, pyramid.height_px)
        p = self.params
        h = _window_side(box.h, p.min_window_px)
        w = _window_side(box.w, p.min_window_px)
        self._window = hann_window(h, w)
        self._filter = CorrelationFilter(gaussian_peak(h, w, p.sigma_px), p.epsilon)
        raw = pyramid.window(box.cx, box.cy, w, h, 1.0)
        training = []
        for _ in range(p.n_init_warps):
            linear = random_affine(self._rng, p.warp_rotation_rad, p.warp_distortion)
            training.append(preprocess(warp_about_centre(raw, linear), self._window)[None])
        self._filter.fit(training)
        self._box = box
        self._frame_shape = (pyramid.height_px, pyramid.width_px)
        response = self._filter.respond(self._features(pyramid, box.cx, box.cy))
        return TrackResult(box, psr(response, p.psr_exclude_px), True, (box.cx, box.cy))

    def update(self, image: npt.NDArray[np.uint8]) -> TrackResult:
        """Find the target in this frame; below the PSR threshold report it lost.

        Raises:
            ValueError: a malformed frame, a frame of another size, or no init first.
        """
        if self._box is None or self._filter is None:
            raise ValueError("call init(frame, box) before update(frame)")
        p = self.params
        pyramid = self._pyramid(image)
        box = self._box
        response = self._filter.respond(self._features(pyramid, box.cx, box.cy))
        confidence = psr(response, p.psr_exclude_px)
        h, w = response.shape
        iy, ix = np.unravel_index(int(np.argmax(response)), response.shape)
        # g peaks mid-window, so the peak's offset from the middle is the shift.
        dy, dx = int(iy) - h // 2, int(ix) - w // 2
        peak = (box.cx + float(dx), box.cy + float(dy))
        if confidence < p.psr_threshold:
            return TrackResult(box, confidence, False, peak)
        # The centre stays inside the frame, whatever the filter says.
        cx = min(max(box.cx + dx, 0.0), float(self._frame_shape[1]))
        cy = min(max(box.cy + dy, 0.0), float(self._frame_shape[0]))
        box = BoxPx.from_center(cx, cy, box.w, box.h)
        self._box = box
        self._filter.update(self._features(pyramid, box.cx, box.cy), p.learning_rate)
        return TrackResult(box, confidence, True, peak)
