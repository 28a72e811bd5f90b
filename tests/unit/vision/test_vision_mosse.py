"""The paper's MOSSE: preprocessing, PSR, the closed-form filter and the tracker."""

from __future__ import annotations

import math

import numpy as np
import pytest
from vision_images import shifted, textured_frame

from sketchpilot.errors import CommandRejected
from sketchpilot.geometry import BoxPx
from sketchpilot.vision.mosse import (
    CorrelationFilter,
    MosseParams,
    MosseTracker,
    gaussian_peak,
    hann_window,
    preprocess,
    psr,
)


def test_hann_window_is_zero_free_peaks_in_the_middle_and_is_symmetric() -> None:
    w = hann_window(9, 12)
    assert w.shape == (9, 12)
    assert w.dtype == np.float32
    assert np.all(w > 0)
    assert np.allclose(w, w[::-1, ::-1])
    assert w[4, 5] == pytest.approx(w.max(), rel=0.05)
    assert w[0, 0] < 0.05


def test_preprocess_takes_the_log_and_normalises_to_mean_zero_and_unit_norm() -> None:
    patch = np.array([[0.0, 1.0], [3.0, 7.0]], dtype=np.float32)
    ones = np.ones((2, 2), np.float32)
    out = preprocess(patch, ones)
    logged = np.log(patch + 1)
    expected = (logged - logged.mean()) / np.linalg.norm(logged - logged.mean())
    assert np.allclose(out, expected, atol=1e-6)
    assert out.mean() == pytest.approx(0.0, abs=1e-6)
    assert float(np.sum(out * out)) == pytest.approx(1.0, rel=1e-5)


def test_preprocess_multiplies_by_the_window_after_normalising() -> None:
    patch = np.array([[0.0, 1.0], [3.0, 7.0]], dtype=np.float32)
    window = np.array([[1.0, 0.5], [0.25, 0.0]], dtype=np.float32)
    unwindowed = preprocess(patch, np.ones((2, 2), np.float32))
    assert np.allclose(preprocess(patch, window), unwindowed * window, atol=1e-6)


def test_preprocess_turns_a_flat_patch_into_zeros_instead_of_dividing_by_zero() -> None:
    out = preprocess(np.full((8, 8), 77.0, np.float32), hann_window(8, 8))
    assert np.all(out == 0.0)


def test_preprocess_rejects_a_window_of_another_shape() -> None:
    with pytest.raises(ValueError, match="shape"):
        preprocess(np.zeros((8, 8), np.float32), hann_window(8, 9))


def test_gaussian_peak_is_one_at_the_middle_pixel_with_the_given_sigma() -> None:
    g = gaussian_peak(16, 20, 2.0)
    assert np.unravel_index(int(np.argmax(g)), g.shape) == (8, 10)
    assert g[8, 10] == pytest.approx(1.0)
    assert g[8, 12] == pytest.approx(math.exp(-4 / 8), rel=1e-5)


def test_psr_leaves_the_11x11_window_around_the_peak_out_of_the_sidelobe() -> None:
    # Sidelobe: alternating 0 and 2 (mean 1, std 1); inside the 11x11 window, values
    # that would change both if they were counted.
    response = np.zeros((32, 32), np.float32)
    response[:, 1::2] = 2.0
    response[10:21, 10:21] = 5.0
    response[15, 15] = 9.0
    sidelobe = np.ones((32, 32), bool)
    sidelobe[10:21, 10:21] = False
    values = response[sidelobe]
    expected = (9.0 - values.mean()) / values.std()
    assert psr(response) == pytest.approx(expected, rel=1e-6)
    assert psr(response) == pytest.approx(8.0, rel=0.02)


def test_psr_cuts_the_peak_window_circularly_at_the_edge() -> None:
    response = np.zeros((24, 24), np.float32)
    response[:, ::2] = 1.0
    response[0, 0] = 10.0
    mask = np.ones((24, 24), bool)
    idx = np.arange(-5, 6) % 24
    mask[np.ix_(idx, idx)] = False
    values = response[mask]
    assert psr(response) == pytest.approx((10.0 - values.mean()) / values.std(), rel=1e-6)


def test_psr_of_a_flat_sidelobe_is_zero_not_infinite() -> None:
    response = np.zeros((20, 20), np.float32)
    response[10, 10] = 1.0
    assert psr(response) == 0.0


def test_psr_rejects_a_response_with_no_sidelobe_left() -> None:
    with pytest.raises(ValueError, match="sidelobe"):
        psr(np.random.default_rng(0).normal(size=(11, 11)).astype(np.float32))
    with pytest.raises(ValueError, match="2-D"):
        psr(np.zeros(30, np.float32))


def test_the_closed_form_filter_on_its_own_training_patch_peaks_at_the_centre() -> None:
    rng = np.random.default_rng(5)
    patch = textured_frame(rng, 48, 64)[:, :, 0].astype(np.float32)
    window = hann_window(48, 64)
    f = CorrelationFilter(gaussian_peak(48, 64, 2.0), epsilon=1e-5)
    f.fit([preprocess(patch, window)[None]])
    response = f.respond(preprocess(patch, window)[None])
    assert np.unravel_index(int(np.argmax(response)), response.shape) == (24, 32)
    # Trained on one patch alone, the filter reproduces g almost exactly.
    assert np.allclose(response, gaussian_peak(48, 64, 2.0), atol=0.02)
    assert psr(response) > 20


def test_the_filter_response_moves_with_the_patch() -> None:
    rng = np.random.default_rng(6)
    big = textured_frame(rng, 80, 80)[:, :, 0].astype(np.float32)
    window = hann_window(64, 64)
    f = CorrelationFilter(gaussian_peak(64, 64, 2.0), epsilon=1e-5)
    f.fit([preprocess(big[8:72, 8:72], window)[None]])
    # The content moves 3 right and 2 down inside the window.
    response = f.respond(preprocess(big[6:70, 5:69], window)[None])
    assert np.unravel_index(int(np.argmax(response)), response.shape) == (34, 35)


def test_a_window_transformed_once_responds_and_teaches_as_the_window_itself() -> None:
    rng = np.random.default_rng(7)
    window = hann_window(32, 32)
    windows = [preprocess(textured_frame(rng, 32, 32)[:, :, 0], window)[None] for _ in range(3)]
    by_window = CorrelationFilter(gaussian_peak(32, 32, 2.0), epsilon=1e-5)
    by_spectrum = CorrelationFilter(gaussian_peak(32, 32, 2.0), epsilon=1e-5)
    for f in (by_window, by_spectrum):
        f.fit([windows[0]])
    by_window.update(windows[1], 0.125, (1.5, -0.5))
    by_spectrum.update_spectrum(by_spectrum.spectrum(windows[1]), 0.125, (1.5, -0.5))
    spectrum = by_spectrum.spectrum(windows[2])
    assert np.array_equal(by_window.respond(windows[2]), by_spectrum.respond_spectrum(spectrum))
    # A learnt window moves the response (the update is not a no-op).
    assert not np.allclose(by_window.respond(windows[2]), by_window.respond(windows[1]))
    with pytest.raises(ValueError, match=r"\(C, 32, 32\)"):
        by_spectrum.spectrum(np.zeros((1, 16, 16), np.float32))


def test_filter_misuse_is_a_clear_error() -> None:
    f = CorrelationFilter(gaussian_peak(16, 16, 2.0), epsilon=1e-5)
    with pytest.raises(ValueError, match="fit"):
        f.respond(np.zeros((1, 16, 16), np.float32))
    with pytest.raises(ValueError, match="empty"):
        f.fit([])
    with pytest.raises(ValueError, match=r"\(C, 16, 16\)"):
        f.fit([np.zeros((16, 16), np.float32)])


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("learning_rate", 0.0),
        ("learning_rate", 1.5),
        ("sigma_px", 0.0),
        ("n_init_warps", 0),
        ("psr_exclude_px", 10),
        ("epsilon", 0.0),
        ("psr_threshold", -1.0),
        ("min_window_px", 12),
    ],
)
def test_mosse_params_reject_values_outside_their_range(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        MosseParams(**{field: value})  # type: ignore[arg-type]


def test_mosse_params_default_to_the_papers_values() -> None:
    p = MosseParams()
    assert (p.learning_rate, p.sigma_px, p.n_init_warps) == (0.125, 2.0, 8)
    assert (p.psr_threshold, p.psr_exclude_px) == (7.0, 11)


def test_paper_tracker_follows_integer_steps_with_psr_in_the_papers_range() -> None:
    image = textured_frame(np.random.default_rng(7))
    tracker = MosseTracker(MosseParams(), np.random.default_rng(0))
    first = tracker.init(image, BoxPx(140, 100, 48, 40))
    assert first.ok
    for step in range(1, 6):
        result = tracker.update(shifted(image, 3 * step, -2 * step))
        assert result.ok
        assert 20 <= result.psr <= 60
    assert result.box_px.x == pytest.approx(140 + 15)
    assert result.box_px.y == pytest.approx(100 - 10)
    assert (result.box_px.w, result.box_px.h) == (48, 40)


def test_paper_tracker_reports_lost_below_psr_7_and_neither_moves_nor_learns() -> None:
    image = textured_frame(np.random.default_rng(8))
    tracker = MosseTracker(MosseParams(), np.random.default_rng(0))
    tracker.init(image, BoxPx(140, 100, 48, 40))
    other = textured_frame(np.random.default_rng(99))
    result = tracker.update(other)
    assert not result.ok
    assert result.psr < 7
    assert result.box_px == BoxPx(140, 100, 48, 40)
    # Nothing was learnt from the wrong frame: the target is found again at once.
    back = tracker.update(image)
    assert back.ok and back.psr > 20
    assert back.box_px == BoxPx(140, 100, 48, 40)


def test_paper_tracker_with_the_same_seed_gives_the_same_output() -> None:
    image = textured_frame(np.random.default_rng(9))
    frames = [shifted(image, 1.5 * k, 0.7 * k) for k in range(6)]

    def run(seed: int) -> list[tuple[float, ...]]:
        tracker = MosseTracker(MosseParams(), np.random.default_rng(seed))
        out = [tuple(tracker.init(frames[0], BoxPx(100, 80, 40, 40)).box_px.as_list())]
        for f in frames[1:]:
            r = tracker.update(f)
            out.append((*r.box_px.as_list(), r.psr))
        return out

    assert run(3) == run(3)
    assert run(3) != run(4)  # the warps, and so the PSR, depend on the seed


def test_paper_tracker_accepts_grey_and_bgra_frames_as_documented() -> None:
    image = textured_frame(np.random.default_rng(10))
    grey = image[:, :, 1].copy()
    bgra = np.dstack([image, np.full(image.shape[:2], 255, np.uint8)])
    for frame in (grey, grey[:, :, None], bgra):
        tracker = MosseTracker(MosseParams(), np.random.default_rng(0))
        tracker.init(frame, BoxPx(100, 80, 40, 40))
        assert tracker.update(frame).ok


@pytest.mark.parametrize(
    ("frame", "message"),
    [
        (np.zeros((100, 100, 3), np.float32), "uint8"),
        (np.zeros((100, 100, 2), np.uint8), "shape"),
        (np.zeros((4, 100, 100, 3), np.uint8), "shape"),
        (np.zeros((0, 100, 3), np.uint8), "empty"),
        ([[1, 2], [3, 4]], "numpy array"),
    ],
)
def test_paper_tracker_rejects_malformed_frames_clearly(frame: object, message: str) -> None:
    tracker = MosseTracker(MosseParams(), np.random.default_rng(0))
    with pytest.raises(ValueError, match=message):
        tracker.init(frame, BoxPx(10, 10, 20, 20))  # type: ignore[arg-type]


def test_paper_tracker_clips_a_box_partly_outside_and_rejects_one_wholly_outside() -> None:
    image = textured_frame(np.random.default_rng(11))
    tracker = MosseTracker(MosseParams(), np.random.default_rng(0))
    result = tracker.init(image, BoxPx(-20, -10, 60, 50))
    assert result.box_px == BoxPx(0, 0, 40, 40)
    with pytest.raises(CommandRejected, match="not inside"):
        tracker.init(image, BoxPx(400, 10, 20, 20))
    with pytest.raises(CommandRejected, match="not inside"):
        tracker.init(image, BoxPx(-30, 10, 30.5, 20))
    with pytest.raises(ValueError, match="positive"):
        tracker.init(image, BoxPx(10, 10, 0, 20))
    with pytest.raises(ValueError, match="positive"):
        tracker.init(image, BoxPx(10, 10, 20, -5))


def test_paper_tracker_runs_on_a_frame_smaller_than_its_window() -> None:
    # The window (the box grown to 16 px) is larger than the 12x10 frame: the edge
    # pixels repeat, and the tracker still answers.
    tiny = textured_frame(np.random.default_rng(12), 10, 12)
    tracker = MosseTracker(MosseParams(), np.random.default_rng(0))
    tracker.init(tiny, BoxPx(2, 2, 8, 6))
    result = tracker.update(tiny)
    assert result.ok
    assert result.box_px == BoxPx(2, 2, 8, 6)


def test_paper_tracker_refuses_update_before_init_and_a_frame_of_another_size() -> None:
    image = textured_frame(np.random.default_rng(13))
    tracker = MosseTracker(MosseParams(), np.random.default_rng(0))
    with pytest.raises(ValueError, match="init"):
        tracker.update(image)
    tracker.init(image, BoxPx(100, 80, 40, 40))
    with pytest.raises(ValueError, match="frame size changed"):
        tracker.update(image[:200])


def test_paper_tracker_rejects_wrong_construction_arguments() -> None:
    with pytest.raises(ValueError, match="Generator"):
        MosseTracker(MosseParams(), 42)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="MosseParams"):
        MosseTracker(None, np.random.default_rng(0))  # type: ignore[arg-type]
