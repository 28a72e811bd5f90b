"""A small target that stands out in colour more than in grey: the learned tracker's
checking filter looks at the channel that shows it (sketchpilot.vision.contrast)."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest

import sketchpilot.vision.learned as learned
from sketchpilot.geometry import BoxPx
from sketchpilot.vision.contrast import channel_contrasts, standout_channel
from sketchpilot.vision.learned import LearnedParams, LearnedTracker
from sketchpilot.vision.synthetic import SyntheticParams, SyntheticScene

Image = npt.NDArray[np.uint8]


def _disc_on_green(disc_bgr: tuple[int, int, int], radius: float = 6.0) -> tuple[Image, BoxPx]:
    """A disc of one colour on a noisy green background, and the disc's box."""
    rng = np.random.default_rng(5)
    frame = np.zeros((120, 160, 3), np.float64)
    frame[:, :, 1] = 100.0
    frame += rng.normal(0.0, 8.0, frame.shape)
    ys, xs = np.mgrid[0:120, 0:160]
    inside = (xs - 80.0) ** 2 + (ys - 60.0) ** 2 <= radius**2
    frame[inside] = disc_bgr
    box = BoxPx.from_center(80.0, 60.0, 2 * radius, 2 * radius)
    return np.clip(frame, 0, 255).astype(np.uint8), box


def test_a_red_disc_as_grey_as_the_grass_is_seen_in_red() -> None:
    # Red 196 and green 100 are the same grey (0.299 x 196 = 0.587 x 100): in grey the
    # disc is all but gone; in red it is 196 levels from its surroundings.
    frame, box = _disc_on_green((0, 0, 196))
    contrasts = channel_contrasts(frame, box)
    assert contrasts["grey"] < 0.5 < 5.0 < contrasts["red"]
    assert standout_channel(frame, box) == 2


def test_grey_stays_where_it_shows_the_target_as_well_or_nothing_does() -> None:
    # A white disc stands out in grey as much as in any channel.
    white, box = _disc_on_green((255, 255, 255))
    assert standout_channel(white, box) is None
    # A grey frame: every channel is the same picture.
    grey = np.repeat(white[:, :, 1:2], 3, axis=2)
    assert standout_channel(grey, box) is None
    # A disc of the background's own colour: no channel shows it clearly.
    hidden, box = _disc_on_green((0, 100, 0))
    assert standout_channel(hidden, box) is None
    # A box over the whole frame leaves no ring about it.
    assert standout_channel(white, BoxPx(0.0, 0.0, 160.0, 120.0)) is None


def _tiny_disc_frames(seed: int) -> tuple[list[Image], SyntheticScene]:
    # bench/tracker.py --timing-only's 8 px scene: an 8 px disc crossing a 640x360 frame
    # (seeds 0 and 2: discs whose grey is close to their surroundings').
    params = SyntheticParams(radius_px=4.0, scale_end=1.0, path_px=(120, 60))
    scene = SyntheticScene(params, np.random.default_rng([seed, 8]))
    return [scene.frame(k) for k in range(scene.n_frames)], scene


@pytest.mark.parametrize("seed", [0, 2])
def test_an_8_px_target_is_ok_and_cheap_where_it_stands_out_in_colour(
    seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    frames, scene = _tiny_disc_frames(seed)
    counts = {}
    for sees_colour in (True, False):
        if not sees_colour:
            monkeypatch.setattr(learned, "standout_channel", lambda bgr, box: None)
        tracker = LearnedTracker(LearnedParams(), np.random.default_rng(seed))
        tracker.init(frames[0], scene.box(0))
        results = [tracker.update(frame) for frame in frames[1:]]
        ious = [r.box_px.iou(scene.box(k + 1)) for k, r in enumerate(results)]
        # The network holds the disc either way.
        assert np.mean(ious) > 0.7, ious
        assert all(iou > 0.3 for r, iou in zip(results, ious, strict=True) if r.ok)
        counts[sees_colour] = (sum(r.ok for r in results), tracker.asked)
    n = len(frames) - 1
    ok, asked = counts[True]
    # Seen in its channel, the filter is sure of it: ok on nearly every frame, and it
    # coasts, so the network runs on well under half of them.
    assert ok >= 0.95 * n and asked <= 0.5 * n, counts
    # In grey, the filter's PSR stays about 4: not ok, and the network on every frame.
    grey_ok, grey_asked = counts[False]
    assert grey_ok <= 0.05 * n and grey_asked == n, counts


def test_a_target_whose_window_is_not_at_the_cell_floor_keeps_grey() -> None:
    # A 32 px box: the window is padding x the box (cells over a pixel), as before.
    frame, box = _disc_on_green((0, 0, 196), radius=16.0)
    assert standout_channel(frame, box) == 2
    tracker = LearnedTracker(LearnedParams(), np.random.default_rng(0))
    tracker.init(frame, box)
    assert tracker._channel is None
    small, small_box = _disc_on_green((0, 0, 196))
    tracker.init(small, small_box)
    assert tracker._channel == 2
