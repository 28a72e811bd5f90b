"""The learned tracker's checking filter coasts between the network's frames."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from sketchpilot.geometry import BoxPx, Pose
from sketchpilot.sim.config import SimConfig
from sketchpilot.sim.engine import SimWorld
from sketchpilot.vision.learned import LearnedParams, LearnedTracker
from sketchpilot.vision.synthetic import SyntheticParams, SyntheticScene
from sketchpilot.vision.tracker import TrackResult

Image = npt.NDArray[np.uint8]


def _track(
    params: LearnedParams, frames: list[Image], first: BoxPx
) -> tuple[list[TrackResult], list[bool]]:
    """The results on frames[1:] and whether the network was asked on each."""
    tracker = LearnedTracker(params, np.random.default_rng(0))
    tracker.init(frames[0], first)
    results, asked = [], []
    for frame in frames[1:]:
        before = tracker.asked
        results.append(tracker.update(frame))
        asked.append(tracker.asked > before)
    return results, asked


def test_between_the_network_s_frames_the_filter_coasts_on_the_target() -> None:
    # A target that moves, grows fast and turns: the filter alone follows it on up to
    # coast_frames frames in a row, its box about as near the target as the network's
    # (the size goes on growing as it did; kept as it was, the coasted boxes' IoU
    # falls from 0.86 to 0.82).
    params = SyntheticParams(
        width_px=320,
        height_px=180,
        radius_px=16,
        scale_end=1.6,
        turn_end_rad=1.5,
        path_px=(90, 30),
        n_frames=60,
    )
    scene = SyntheticScene(params, np.random.default_rng(3))
    frames = [scene.frame(k) for k in range(scene.n_frames)]
    for coast in (0, 2):
        results, asked = _track(LearnedParams(coast_frames=coast), frames, scene.box(0))
        ious = np.array([r.box_px.iou(scene.box(k + 1)) for k, r in enumerate(results)])
        assert all(r.ok for r in results) and min(ious) > 0.5, ious
        runs = "".join("." if a else "c" for a in asked).split(".")
        assert max(len(r) for r in runs) <= coast
        if not coast:
            assert all(asked)
            continue
        # It coasts on about half the frames (two in three at most; as the target
        # turns and grows, the filter's PSR falls under rejoin_psr until the network's
        # next sure frame teaches it).
        assert sum(asked) <= 0.55 * len(asked), asked
        by_network, coasted = ious[np.array(asked)], ious[~np.array(asked)]
        assert float(np.mean(coasted)) > max(0.84, float(np.mean(by_network)) - 0.05), coasted


def test_the_network_is_asked_again_as_soon_as_the_filter_is_unsure() -> None:
    # The target jumps 1.2 box sides (the picture shifts): the filter's window is
    # left on background, its PSR falls, and the network looks on that very frame and
    # on every frame until ok is back; never a coast after a frame that was not ok.
    params = SyntheticParams(
        width_px=320, height_px=180, radius_px=16, scale_end=1.0, path_px=(20, 0), n_frames=40
    )
    scene = SyntheticScene(params, np.random.default_rng(2))
    shift = round(1.2 * scene.box(20).w)
    frames = [scene.frame(k) for k in range(20)]
    frames += [np.roll(scene.frame(k), shift, axis=1) for k in range(20, 40)]
    results, asked = _track(LearnedParams(), frames, scene.box(0))
    assert not all(asked[:19]) and asked[19], asked
    assert not results[19].ok
    assert all(asked[k] for k in range(1, len(results)) if not results[k - 1].ok)
    assert results[-1].ok and abs(results[-1].box_px.cx - scene.box(39).cx - shift) < 4


def test_coasting_round_the_simulator_s_ball_does_not_slide_with_its_pattern() -> None:
    # Circling the ball (facing it, with a yaw wobble so that it moves in the image),
    # its pattern slides across it as the view turns, and a correlation filter follows
    # the pattern: its peak lies a few pixels from the network's find. Coasting from
    # where the filter's peak lay from the network's find on its last frame keeps the
    # coasted boxes about where the network's are across the image (about 2 px to the
    # side of them; from the filter's peak alone, 7 px).
    world = SimWorld(SimConfig())
    try:
        bx, by, bz = world.truth(0).object("ball").position_m
        frames: list[Image] = []
        truth: list[BoxPx] = []
        for k in range(40):
            t = k / 39
            angle = math.pi - 0.6 + 1.2 * t
            x, y = bx + 1.4 * math.cos(angle), by + 1.4 * math.sin(angle)
            yaw = math.atan2(by - y, bx - x) + 0.18 * math.sin(5.0 * math.pi * t)
            world.place(Pose(x, y, bz + 0.15, yaw))
            frame = world.render()
            ball = frame.truth.object("ball")
            assert ball.visible and ball.box_px is not None
            frames.append(frame.image)
            truth.append(ball.box_px)
    finally:
        world.close()
    results, asked = _track(LearnedParams(), frames, truth[0])
    errors = np.array([r.box_px.cx - b.cx for r, b in zip(results, truth[1:], strict=True)])
    assert all(r.ok for r in results) and sum(not a for a in asked) >= 8, asked
    by_network, coasted = errors[np.array(asked)], errors[~np.array(asked)]
    assert abs(float(np.mean(coasted)) - float(np.mean(by_network))) < 3.0, (coasted, by_network)
