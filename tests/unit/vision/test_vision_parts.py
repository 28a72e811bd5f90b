"""The tracker's parts: frame checks and windows, features, colour, scale, scoring."""

from __future__ import annotations

import math

import numpy as np
import pytest
from vision_images import textured_frame, zoomed

from sketchpilot.errors import CommandRejected
from sketchpilot.geometry import BoxPx
from sketchpilot.vision.colour import ColourModel, ColourParams
from sketchpilot.vision.features import grey, grey_gradient, orientation_channels
from sketchpilot.vision.image import FramePyramid, box_in_frame, to_bgr, to_grey
from sketchpilot.vision.mosse import hann_window
from sketchpilot.vision.scale import ScaleParams, ScaleSearch, parabola_offset, peak_cells
from sketchpilot.vision.score import IOU_THRESHOLDS, Score, pooled, score, success_auc


def ramp(height: int, width: int) -> np.ndarray:
    """A frame whose grey value is its column index (0..width-1), as uint8."""
    return np.tile(np.arange(width, dtype=np.uint8), (height, 1))


def test_a_window_is_centred_on_the_given_point_in_continuous_coordinates() -> None:
    frame = FramePyramid(2 * ramp(40, 120))  # grey value 2 x column
    # Pixel i spans [i, i+1): the point x = 60.5 is the centre of pixel 60.
    window = frame.window(60.5, 20.5, 9, 5, 1.0)
    assert window[2, 4] == pytest.approx(120.0)
    assert window[2, 0] == pytest.approx(112.0)
    # x = 60.0 lies between pixels 59 and 60.
    half = frame.window(60.0, 20.5, 8, 4, 1.0)
    assert half[2, 4] == pytest.approx(119.0)


@pytest.mark.parametrize("channels", [1, 3])
@pytest.mark.parametrize("px_per_cell", [1.5, 3.0, 5.0])
def test_a_shrunk_window_samples_the_frame_where_it_should(
    px_per_cell: float, channels: int
) -> None:
    # A smooth ramp survives the frame halvings, so the samples must fall on the ramp.
    # (A ramp of 2 grey levels a column, so that every halving's average is a whole
    # number and no rounding hides an offset.)
    pixels = 2 * ramp(120, 120)
    frame = FramePyramid(pixels if channels == 1 else np.dstack([pixels] * 3))
    window = frame.window(60.5, 60.5, 11, 11, px_per_cell)
    expected = 2 * (60.0 + px_per_cell * (np.arange(11) - 5))
    assert np.allclose(window[5], expected, atol=0.5)


def test_a_window_over_the_edge_repeats_the_edge_pixels() -> None:
    window = FramePyramid(ramp(10, 10)).window(1.0, 5.0, 8, 8, 1.0)
    assert np.all(window[:, :3] == 0.0)


def test_a_local_pyramid_cuts_the_same_windows_without_halving_the_whole_frame() -> None:
    # Odd and even frame sides, windows inside, over the edge and wholly outside, at
    # the frame's resolution and one to three halvings down.
    rng = np.random.default_rng(7)
    shrunk = 0
    for _ in range(300):
        height, width = (int(n) for n in rng.integers(12, 300, 2))
        shape = (height, width, 3) if rng.random() < 0.5 else (height, width)
        pixels = rng.integers(0, 256, shape, dtype=np.uint8)
        cx, cy = rng.uniform(-60, width + 60), rng.uniform(-60, height + 60)
        out_w, out_h = (int(n) for n in rng.integers(3, 64, 2))
        cell = float(rng.choice([rng.uniform(0.5, 2.0), rng.uniform(2.0, 12.0)]))
        local = FramePyramid(pixels, local=True)
        window = local.window_u8(cx, cy, out_w, out_h, cell)
        assert np.array_equal(window, FramePyramid(pixels).window_u8(cx, cy, out_w, out_h, cell))
        # (no level of the whole frame was made: only the pixels under the window)
        assert len(local._levels) == 1
        shrunk += cell > 2.0 and min(height, width) >= 8
    assert shrunk > 100
    # A window wholly past an edge reads the edge's pixels alone.
    pixels = np.random.default_rng(0).integers(0, 256, (100, 120), dtype=np.uint8)
    for cy, cell in ((38.81, 10.605), (3.91, 2.995), (39.56, 3.581)):
        local = FramePyramid(pixels, local=True).window_u8(400.0, cy, 48, 48, cell)
        assert np.array_equal(local, FramePyramid(pixels).window_u8(400.0, cy, 48, 48, cell))


def test_grid_sampling_of_a_bgr_frame_gives_grey_values() -> None:
    bgr = np.dstack([ramp(50, 100)] * 3)
    frame = FramePyramid(bgr)
    grid_u = np.array([[-2.0, 0.0, 2.0]], np.float32)
    grid_v = np.zeros_like(grid_u)
    assert np.allclose(frame.sample(50.5, 25.5, 1.0, grid_u, grid_v), [[48.0, 50.0, 52.0]])


def test_frames_are_converted_to_grey_and_bgr_as_documented() -> None:
    bgr = textured_frame(np.random.default_rng(1), 20, 30)
    assert to_grey(bgr).shape == (20, 30)
    assert to_grey(bgr[:, :, 0]).shape == (20, 30)
    assert to_grey(bgr[:, :, :1]).shape == (20, 30)
    bgra = np.dstack([bgr, bgr[:, :, :1]])
    assert np.array_equal(to_grey(bgra), to_grey(bgr))
    assert np.array_equal(to_bgr(bgra), bgr)
    assert to_bgr(bgr[:, :, 0]).shape == (20, 30, 3)
    assert to_bgr(bgr) is bgr


def test_box_in_frame_clips_and_rejects_boxes_that_miss_the_frame() -> None:
    assert box_in_frame(BoxPx(-5, -5, 10, 10), 20, 20) == BoxPx(0, 0, 5, 5)
    with pytest.raises(CommandRejected, match="20x10"):
        box_in_frame(BoxPx(25, 0, 4, 4), 20, 10)
    with pytest.raises(ValueError, match="BoxPx"):
        box_in_frame((1, 2, 3, 4), 20, 10)  # type: ignore[arg-type]


def test_grey_features_have_unit_energy_before_the_window() -> None:
    patch = textured_frame(np.random.default_rng(2), 32, 32)[:, :, 0].astype(np.float32)
    ones = np.ones((32, 32), np.float32)
    out = grey(patch, ones)
    assert out.shape == (1, 32, 32)
    assert float(np.sum(out**2)) == pytest.approx(1.0, rel=1e-5)


def test_grey_gradient_features_have_the_documented_channels_and_energy() -> None:
    patch = textured_frame(np.random.default_rng(3), 32, 40)[:, :, 0].astype(np.float32)
    out = grey_gradient(patch, np.ones((32, 40), np.float32), n_bins=4, gradient_weight=1.0)
    assert out.shape == (5, 32, 40)
    assert float(np.sum(out**2)) == pytest.approx(1.0, rel=1e-4)
    assert float(np.sum(out[0] ** 2)) == pytest.approx(0.5, rel=1e-4)
    windowed = grey_gradient(patch, hann_window(32, 40))
    assert np.all(np.abs(windowed[:, 0, :]) < 1e-3)


def test_orientation_channels_answer_to_edges_of_their_own_orientation() -> None:
    vertical_edge = np.zeros((24, 24), np.float32)
    vertical_edge[:, 12:] = 200.0
    channels = orientation_channels(vertical_edge, 4, 3)
    energy = channels.sum(axis=(1, 2))
    # Bin 0 differentiates along x, so it sees a vertical edge; bin 2 (along y) does not.
    assert energy[0] > 10 * energy[2]
    assert energy[1] == pytest.approx(energy[3], rel=1e-3)


def test_colour_model_tells_the_targets_colour_from_the_background() -> None:
    window = np.zeros((32, 32, 3), np.uint8)
    window[:, :] = (30, 140, 30)  # green background
    window[12:20, 12:20] = (20, 20, 220)  # red target, 8x8 about cell (16, 16)
    model = ColourModel(ColourParams(), (32, 32), 8, 8)
    model.fit(window)
    likelihood = model.likelihood(window)
    assert likelihood[16, 16] > 0.95
    assert likelihood[2, 2] < 0.05
    response = model.respond(window)
    iy, ix = np.unravel_index(int(np.argmax(response)), response.shape)
    assert abs(int(iy) - 16) <= 1 and abs(int(ix) - 16) <= 1


def disc_window(
    cx: float, cy: float, radius: float, background: tuple[int, int, int]
) -> np.ndarray:
    """A 64x64 BGR window: a white disc with black spots on a flat background."""
    window = np.full((64, 64, 3), background, np.uint8)
    ys, xs = np.mgrid[:64, :64]
    inside = (xs - cx) ** 2 + (ys - cy) ** 2 <= radius**2
    spots = inside & ((xs // 4 + ys // 4) % 3 == 0)
    window[inside] = (235, 235, 235)
    window[spots] = (15, 15, 15)
    return window


def test_the_silhouette_finds_a_well_separated_targets_centre_and_size() -> None:
    model = ColourModel(ColourParams(), (64, 64), 20, 20)
    model.fit(disc_window(32, 32, 10, (150, 110, 90)))
    # The disc moved 5 cells right and 3 up, and grew by a fifth.
    silhouette = model.silhouette(disc_window(37, 29, 12, (150, 110, 90)), (0.0, 0.0))
    assert silhouette.contrast > 0.7
    assert silhouette.weight == 1.0
    assert silhouette.offset_cells is not None
    dx, dy = silhouette.offset_cells
    assert dx == pytest.approx(5.0, abs=1.0)
    assert dy == pytest.approx(-3.0, abs=1.0)
    assert silhouette.size_ratio == pytest.approx(1.2, abs=0.08)
    # Measured about the disc's own centre, it is where the silhouette says.
    about = model.silhouette(disc_window(37, 29, 12, (150, 110, 90)), (5.0, -3.0))
    assert about.offset_cells is not None
    assert max(abs(v) for v in about.offset_cells) < 0.6


def test_the_silhouette_leaves_out_a_likely_coloured_object_beside_the_target() -> None:
    model = ColourModel(ColourParams(), (64, 64), 20, 20)
    model.fit(disc_window(32, 32, 10, (150, 110, 90)))
    window = disc_window(32, 32, 10, (150, 110, 90))
    window[16:48, 44:48] = (235, 235, 235)  # a white post just right of the target
    silhouette = model.silhouette(window, (0.0, 0.0))
    assert silhouette.offset_cells is not None
    assert max(abs(v) for v in silhouette.offset_cells) < 0.6
    assert silhouette.size_ratio == pytest.approx(1.0, abs=0.05)
    # Every likely pixel counted, the post pulls the centre toward it and swells the size.
    loose = ColourModel(ColourParams(connected=False), (64, 64), 20, 20)
    loose.fit(disc_window(32, 32, 10, (150, 110, 90)))
    pulled = loose.silhouette(window, (0.0, 0.0))
    assert pulled.offset_cells is not None and pulled.offset_cells[0] > 1.0
    assert pulled.size_ratio is not None and pulled.size_ratio > 1.1


def test_the_silhouette_does_not_count_when_the_background_shares_the_targets_colours() -> None:
    model = ColourModel(ColourParams(), (64, 64), 20, 20)
    window = disc_window(32, 32, 10, (150, 110, 90))
    # The same black and white all round the target, as a busy scene would have.
    window[:, :12] = disc_window(32, 32, 40, (0, 0, 0))[:, :12]
    window[:, 52:] = disc_window(32, 32, 40, (0, 0, 0))[:, 52:]
    window[:12] = disc_window(32, 32, 40, (0, 0, 0))[:12]
    window[52:] = disc_window(32, 32, 40, (0, 0, 0))[52:]
    model.fit(window)
    silhouette = model.silhouette(window, (0.0, 0.0))
    assert silhouette.contrast < ColourParams().min_contrast
    assert silhouette.weight == 0.0


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("bins_per_channel", 12),
        ("learning_rate", 0.0),
        ("merge_factor", 1.0),
        ("min_contrast", 0.9),
        ("full_contrast", 1.5),
        ("blob_threshold", 1.0),
        ("centre_extent", 3.0),
        ("size_extent", 0.1),
        ("centre_pull", -0.1),
        ("size_pull", 1.5),
        ("max_scale_change", 0.9),
    ],
)
def test_colour_params_reject_values_outside_their_range(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        ColourParams(**{field: value})  # type: ignore[arg-type]


@pytest.mark.parametrize("zoom", [1.04, 1.1, 0.96, 0.9])
def test_scale_search_recovers_a_one_frame_zoom_within_one_percent(zoom: float) -> None:
    image = textured_frame(np.random.default_rng(4), blur=2.5)
    box = BoxPx(140, 100, 40, 40)
    search = ScaleSearch(ScaleParams(), box.w, box.h)
    search.fit(FramePyramid(to_grey(image)), box.cx, box.cy, box.w, box.h)
    after = FramePyramid(to_grey(zoomed(image, zoom, box.cx, box.cy)))
    assert search.estimate(after, box.cx, box.cy, box.w, box.h) == pytest.approx(zoom, rel=0.01)


def test_scale_search_must_be_fitted_before_estimating() -> None:
    search = ScaleSearch(ScaleParams(), 20, 20)
    frame = FramePyramid(ramp(50, 50))
    with pytest.raises(ValueError, match="fit"):
        search.estimate(frame, 25, 25, 20, 20)
    with pytest.raises(ValueError, match="estimate"):
        search.learn_estimated()
    with pytest.raises(ValueError, match="positive"):
        ScaleSearch(ScaleParams(), 0, 20)


@pytest.mark.parametrize(
    ("field", "value"),
    [("n_scales", 4), ("scale_step", 1.0), ("learning_rate", 0.0), ("min_factor", 1.5)],
)
def test_scale_params_reject_values_outside_their_range(field: str, value: float) -> None:
    with pytest.raises(ValueError, match=field):
        ScaleParams(**{field: value})  # type: ignore[arg-type]


def test_parabola_offset_finds_the_vertex_and_stays_within_half_a_step() -> None:
    # y = -(x - 0.25)^2 sampled at -1, 0, 1.
    assert parabola_offset(-1.5625, -0.0625, -0.5625) == pytest.approx(0.25)
    assert parabola_offset(1.0, 0.0, 1.0) == 0.0  # a minimum, not a peak
    assert parabola_offset(-5.0, 1.0, 1.5) == 0.5  # clipped to half a step


def test_peak_cells_finds_a_sub_cell_peak_from_the_middle_and_wraps_round() -> None:
    ys, xs = np.mgrid[0:16, 0:20]
    # A peak 0.25 cells right of column 13 and on row 5: (3.25, -3) from (10, 8).
    response = -((xs - 13.25) ** 2) - (ys - 5.0) ** 2
    assert peak_cells(response) == pytest.approx((3.25, -3.0))
    # A peak on the first column reads its left neighbour from the last (circularly).
    edge = np.zeros((8, 8))
    edge[4, 0], edge[4, 7], edge[4, 1] = 1.0, 0.5, 0.0
    dx, dy = peak_cells(edge)
    assert dy == 0.0 and -4.5 < dx < -4.0


def test_success_auc_follows_otb_with_21_thresholds() -> None:
    assert len(IOU_THRESHOLDS) == 21
    # A perfect IoU of 1 beats every threshold but the last (IoU > 1 is impossible).
    assert success_auc([1.0, 1.0]) == pytest.approx(20 / 21)
    assert success_auc([0.5]) == pytest.approx(10 / 21)
    assert success_auc([0.0, 0.0]) == 0.0
    assert success_auc([]) == 0.0


def test_score_counts_precision_at_20_px_and_pooled_weights_by_frames() -> None:
    truth = [BoxPx(0, 0, 10, 10)] * 4
    predicted = [BoxPx(0, 0, 10, 10), BoxPx(15, 0, 10, 10), BoxPx(30, 0, 10, 10), truth[0]]
    s = score(predicted, truth)
    assert s.frames == 4
    assert s.precision_20px == pytest.approx(0.75)
    assert s.mean_iou == pytest.approx(0.5)
    a, b = Score(1, 1.0, 1.0, 1.0), Score(3, 0.0, 0.0, 0.0)
    assert pooled([a, b]).success_auc == pytest.approx(0.25)
    assert pooled([]).frames == 0
    with pytest.raises(ValueError, match="3 predicted"):
        score(predicted[:3], truth)
    assert math.isfinite(score([], []).success_auc)


def test_scale_search_on_a_thin_box_sees_no_change_where_there_is_none() -> None:
    image = textured_frame(np.random.default_rng(5), blur=2.5)
    frame = FramePyramid(to_grey(image))
    for w, h in ((2.0, 150.0), (150.0, 3.0)):
        search = ScaleSearch(ScaleParams(), w, h)
        search.fit(frame, 160, 120, w, h)
        assert search.estimate(frame, 160, 120, w, h) == pytest.approx(1.0, abs=0.005)
        grown = FramePyramid(to_grey(zoomed(image, 1.06, 160, 120)))
        assert search.estimate(grown, 160, 120, w, h) == pytest.approx(1.06, rel=0.015)
