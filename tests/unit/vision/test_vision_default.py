"""The default tracker: sub-pixel shifts, zoom, loss and re-acquisition, bad input."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from vision_images import shifted, textured_frame, turning_ball, zoomed

from sketchpilot.errors import CommandRejected
from sketchpilot.geometry import BoxPx
from sketchpilot.vision.colour import ColourParams
from sketchpilot.vision.default import DefaultParams, DefaultTracker
from sketchpilot.vision.features import FeatureKind
from sketchpilot.vision.mosse import MosseParams, MosseTracker
from sketchpilot.vision.synthetic import SyntheticParams, SyntheticScene

BOX = BoxPx(140, 100, 40, 40)


def new_tracker(seed: int = 0, params: DefaultParams | None = None) -> DefaultTracker:
    return DefaultTracker(params or DefaultParams(), np.random.default_rng(seed))


@pytest.mark.parametrize(("dx", "dy"), [(0.3, -0.6), (1.25, 0.75), (-2.4, 1.6), (4.5, -3.5)])
def test_default_tracker_recovers_a_sub_pixel_shift_within_a_quarter_pixel(
    dx: float, dy: float
) -> None:
    image = textured_frame(np.random.default_rng(21))
    tracker = new_tracker()
    tracker.init(image, BOX)
    result = tracker.update(shifted(image, dx, dy))
    assert result.ok
    assert result.box_px.cx - BOX.cx == pytest.approx(dx, abs=0.25)
    assert result.box_px.cy - BOX.cy == pytest.approx(dy, abs=0.25)


def test_default_tracker_follows_a_drifting_patch_without_accumulating_error() -> None:
    image = textured_frame(np.random.default_rng(22))
    tracker = new_tracker()
    tracker.init(image, BOX)
    for k in range(1, 21):
        result = tracker.update(shifted(image, 0.85 * k, -0.45 * k))
        assert result.ok
    assert result.box_px.cx - BOX.cx == pytest.approx(17.0, abs=0.5)
    assert result.box_px.cy - BOX.cy == pytest.approx(-9.0, abs=0.5)


@pytest.mark.parametrize("zoom", [1.25, 0.8])
def test_default_tracker_recovers_a_known_zoom_within_five_percent(zoom: float) -> None:
    image = textured_frame(np.random.default_rng(23), blur=2.5)
    tracker = new_tracker()
    tracker.init(image, BOX)
    steps = 12
    for k in range(1, steps + 1):
        factor = zoom ** (k / steps)
        result = tracker.update(zoomed(image, factor, BOX.cx, BOX.cy))
        assert result.ok
    assert result.box_px.w / BOX.w == pytest.approx(zoom, rel=0.05)
    assert result.box_px.h / BOX.h == pytest.approx(zoom, rel=0.05)
    assert result.box_px.cx == pytest.approx(BOX.cx, abs=1.0)


def test_an_occluder_makes_it_report_lost_and_it_reacquires_when_the_occluder_leaves() -> None:
    params = SyntheticParams(
        width_px=320,
        height_px=240,
        n_frames=60,
        radius_px=20,
        scale_end=1.1,
        path_px=(40, 20),
        occluded_frames=(25, 35),
    )
    scene = SyntheticScene(params, np.random.default_rng(24))
    tracker = new_tracker()
    tracker.init(scene.frame(0), scene.box(0))
    ok = []
    for k in range(1, params.n_frames):
        result = tracker.update(scene.frame(k))
        ok.append(result.ok)
        if result.ok:
            assert result.box_px.iou(scene.box(k)) > 0.5, k
    before, during, after = ok[:23], ok[24:34], ok[44:]
    assert all(before)
    assert sum(during) <= 1  # it notices the card at once (one frame of grace at most)
    assert all(after)  # and is back on the target within ten frames of the card leaving


def test_default_tracker_follows_a_synthetic_sequence_that_moves_turns_and_grows() -> None:
    params = SyntheticParams(
        width_px=320, height_px=240, n_frames=50, radius_px=16, scale_end=1.6, path_px=(80, 50)
    )
    scene = SyntheticScene(params, np.random.default_rng(25))
    tracker = new_tracker()
    tracker.init(scene.frame(0), scene.box(0))
    ious = [tracker.update(scene.frame(k)).box_px.iou(scene.box(k)) for k in range(1, 50)]
    assert min(ious) > 0.5
    assert float(np.mean(ious)) > 0.75


def test_default_tracker_with_the_same_seed_gives_the_same_output() -> None:
    scene = SyntheticScene(
        SyntheticParams(width_px=200, height_px=160, n_frames=8, radius_px=14, path_px=(30, 20)),
        np.random.default_rng(26),
    )

    def run(seed: int) -> list[tuple[float, ...]]:
        tracker = new_tracker(seed)
        tracker.init(scene.frame(0), scene.box(0))
        return [
            (*r.box_px.as_list(), r.psr, r.ok)
            for r in (tracker.update(scene.frame(k)) for k in range(1, 8))
        ]

    assert run(5) == run(5)


def test_default_tracker_psr_is_on_the_papers_scale_when_tracking_well() -> None:
    image = textured_frame(np.random.default_rng(27))
    tracker = new_tracker()
    tracker.init(image, BOX)
    psrs = [tracker.update(shifted(image, k, 0.5 * k)).psr for k in range(1, 6)]
    assert all(p > 20 for p in psrs)


def test_default_tracker_grey_only_and_without_colour_still_tracks() -> None:
    image = textured_frame(np.random.default_rng(28))
    params = dataclasses.replace(
        DefaultParams(), features=FeatureKind.GREY, colour=ColourParams(merge_factor=0.0)
    )
    tracker = new_tracker(params=params)
    tracker.init(image, BOX)
    result = tracker.update(shifted(image, 2.5, -1.5))
    assert result.ok
    assert result.box_px.cx - BOX.cx == pytest.approx(2.5, abs=0.3)


def test_default_tracker_clips_a_box_partly_outside_and_rejects_one_wholly_outside() -> None:
    image = textured_frame(np.random.default_rng(29))
    tracker = new_tracker()
    assert tracker.init(image, BoxPx(300, 200, 40, 60)).box_px == BoxPx(300, 200, 20, 40)
    with pytest.raises(CommandRejected, match="not inside"):
        tracker.init(image, BoxPx(-50, -50, 20, 20))
    with pytest.raises(ValueError, match="positive"):
        tracker.init(image, BoxPx(10, 10, -1, 5))


def test_default_tracker_accepts_grey_and_bgra_and_rejects_other_frames() -> None:
    image = textured_frame(np.random.default_rng(30))
    for frame in (image[:, :, 0].copy(), np.dstack([image, image[:, :, :1]])):
        tracker = new_tracker()
        tracker.init(frame, BOX)
        assert tracker.update(frame).ok
    tracker = new_tracker()
    with pytest.raises(ValueError, match="uint8"):
        tracker.init(image.astype(np.float64), BOX)
    tracker.init(image, BOX)
    with pytest.raises(ValueError, match="shape"):
        tracker.update(np.zeros((240, 320, 5), np.uint8))
    with pytest.raises(ValueError, match="frame size changed"):
        tracker.update(image[:, :300])


def test_default_tracker_runs_on_a_frame_smaller_than_its_window() -> None:
    # A 40x30 frame under a 64-px window: the edge pixels repeat.
    tiny = textured_frame(np.random.default_rng(31), 30, 40)
    tracker = new_tracker()
    tracker.init(tiny, BoxPx(12, 8, 14, 12))
    result = tracker.update(shifted(tiny, 1.0, 0.0))
    assert result.ok
    assert result.box_px.cx == pytest.approx(12 + 7 + 1.0, abs=0.5)


def test_default_tracker_refuses_update_before_init() -> None:
    with pytest.raises(ValueError, match="init"):
        new_tracker().update(textured_frame(np.random.default_rng(32)))


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("padding", 0.5),
        ("min_window_px", 8.0),
        ("max_cells", 8),
        ("min_similarity", 1.0),
        ("search_rings", -1),
        ("search_step", 0.0),
        ("n_orientations", 1),
        ("gradient_weight", 0.0),
        ("features", "grey"),
        ("mosse", None),
    ],
)
def test_default_params_reject_values_outside_their_range(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        DefaultParams(**{field: value})  # type: ignore[arg-type]


def test_the_box_centre_never_leaves_the_frame() -> None:
    image = textured_frame(np.random.default_rng(33))
    for tracker in (new_tracker(), MosseTracker(MosseParams(), np.random.default_rng(0))):
        tracker.init(image, BoxPx(310, 230, 10, 10))
        for k in range(1, 8):
            box = tracker.update(shifted(image, 3 * k, 3 * k)).box_px
            assert 0 <= box.cx <= 320 and 0 <= box.cy <= 240


def ball_ious(params: DefaultParams, seed: int, speed_px: int) -> list[float]:
    frames, balls = turning_ball(np.random.default_rng(seed), 120, speed_px)
    tracker = new_tracker(params=params)
    cx, cy, r = balls[0]
    tracker.init(frames[0], BoxPx.from_center(cx, cy, 2 * r, 2 * r))
    ious = []
    for image, (cx, cy, r) in zip(frames[1:], balls[1:], strict=True):
        ious.append(tracker.update(image).box_px.iou(BoxPx.from_center(cx, cy, 2 * r, 2 * r)))
    return ious


def test_default_tracker_holds_a_ball_whose_texture_turns_by_its_colour_silhouette() -> None:
    speed_px = 1
    held = [float(np.mean(ball_ious(DefaultParams(), seed, speed_px))) for seed in range(3)]
    # The same tracker without the silhouette follows the texture off the ball.
    plain = DefaultParams(colour=ColourParams(centre_pull=0.0, size_pull=0.0, max_scale_change=2.0))
    slid = [float(np.mean(ball_ious(plain, seed, speed_px))) for seed in range(3)]
    assert np.mean(held) > 0.5
    assert np.mean(held) > np.mean(slid) + 0.15
