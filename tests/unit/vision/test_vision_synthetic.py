"""Synthetic sequences: repeatable frames and exact ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from sketchpilot.vision.synthetic import (
    CrossingParams,
    CrossingScene,
    SyntheticParams,
    SyntheticScene,
)

SMALL = SyntheticParams(width_px=160, height_px=120, n_frames=20, radius_px=12, path_px=(30, 20))


def test_the_same_seed_renders_the_same_frames_in_any_order() -> None:
    a = SyntheticScene(SMALL, np.random.default_rng(7))
    b = SyntheticScene(SMALL, np.random.default_rng(7))
    later = b.frame(9)
    assert np.array_equal(a.frame(9), later)
    assert np.array_equal(a.frame(3), b.frame(3))
    assert a.box(5) == b.box(5)
    other = SyntheticScene(SMALL, np.random.default_rng(8))
    assert not np.array_equal(a.frame(3), other.frame(3))


def test_frames_are_bgr_uint8_of_the_requested_size() -> None:
    frame = SyntheticScene(SMALL, np.random.default_rng(1)).frame(0)
    assert frame.shape == (120, 160, 3)
    assert frame.dtype == np.uint8


def test_the_box_is_the_discs_box_and_grows_as_asked() -> None:
    params = SyntheticParams(
        width_px=160, height_px=120, n_frames=11, radius_px=10, scale_end=2.0, noise_std=0.0
    )
    scene = SyntheticScene(params, np.random.default_rng(2))
    first, last = scene.box(0), scene.box(10)
    assert first.w == pytest.approx(20.0) and first.h == pytest.approx(20.0)
    assert last.w == pytest.approx(40.0)
    # The disc differs from what is behind it: compare a frame with and without it by
    # covering it with the occluder, which paints exactly over the disc's surroundings.
    covered = SyntheticScene(
        SyntheticParams(**{**_fields(params), "occluded_frames": (0, 11)}),
        np.random.default_rng(2),
    )
    diff = np.abs(scene.frame(0).astype(int) - covered.frame(0).astype(int)).sum(axis=2)
    ys, xs = np.nonzero(diff)
    margin = 0.3 * first.w + 1  # the card reaches 1.3 radii from the centre
    assert first.x - margin <= xs.min() and xs.max() <= first.x_max + margin
    assert first.y - margin <= ys.min() and ys.max() <= first.y_max + margin
    centre = diff[int(first.cy), int(first.cx)]
    assert centre > 0


def _fields(params: SyntheticParams) -> dict[str, object]:
    return {name: getattr(params, name) for name in params.__dataclass_fields__}


def test_occluded_frames_show_a_flat_card_over_the_target() -> None:
    params = SyntheticParams(
        width_px=160,
        height_px=120,
        n_frames=10,
        radius_px=12,
        noise_std=0.0,
        occluded_frames=(3, 5),
    )
    scene = SyntheticScene(params, np.random.default_rng(3))
    box = scene.box(4)
    patch = scene.frame(4)[int(box.y) + 2 : int(box.y_max) - 2, int(box.x) + 2 : int(box.x_max) - 2]
    assert np.all(patch == 128)
    box = scene.box(6)
    patch = scene.frame(6)[int(box.y) + 2 : int(box.y_max) - 2, int(box.x) + 2 : int(box.x_max) - 2]
    assert patch.std() > 5


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("width_px", 8),
        ("n_frames", 0),
        ("radius_px", 1.0),
        ("scale_end", 0.0),
        ("noise_std", -1.0),
        ("occluded_frames", (5, 5)),
    ],
)
def test_synthetic_params_reject_values_outside_their_range(field: str, value: object) -> None:
    with pytest.raises(ValueError, match=field):
        SyntheticParams(**{field: value})  # type: ignore[arg-type]


def test_a_frame_index_outside_the_sequence_is_a_clear_error() -> None:
    scene = SyntheticScene(SMALL, np.random.default_rng(4))
    with pytest.raises(ValueError, match="frame index"):
        scene.frame(20)
    with pytest.raises(ValueError, match="frame index"):
        scene.box(-1)


def test_a_crossing_hides_the_disc_behind_the_bar_and_shows_it_again() -> None:
    params = CrossingParams(
        width_px=160,
        height_px=80,
        n_frames=50,
        radius_px=8,
        start_x_px=30,
        speed_px_per_frame=2.0,
        bar_x_px=80,
        bar_width_px=30,
        noise_std=0.0,
    )
    scene = CrossingScene(params, np.random.default_rng(5))
    shares = [scene.visible_share(k) for k in range(scene.n_frames)]
    assert shares[0] == 1.0 and shares[-1] == 1.0
    hidden = [k for k, s in enumerate(shares) if s == 0.0]
    # Wholly hidden while the disc's centre is within 15 - 8 px of the bar's.
    assert hidden == list(range(22, 29))
    assert shares[17] == pytest.approx(9 / 16)  # the disc at 56-72 px, the bar from 65 px
    # The bar is drawn over the disc: the frame there is the same whether it is behind or not.
    bar = slice(66, 94)
    assert np.array_equal(scene.frame(25)[:, bar], scene.frame(0)[:, bar])
    box = scene.box(0)
    patch = scene.frame(0)[int(box.y) : int(box.y_max), int(box.x) : int(box.x_max)]
    later = scene.frame(40)[int(box.y) : int(box.y_max), int(box.x) : int(box.x_max)]
    assert np.abs(patch.astype(int) - later.astype(int)).mean() > 5  # the disc has moved on
    with pytest.raises(ValueError, match="bar_width_px"):
        CrossingParams(bar_width_px=0.0)
    with pytest.raises(ValueError, match="frame index"):
        scene.frame(50)
