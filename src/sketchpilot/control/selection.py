"""Which boxes can be a tracking target: the rules every selection passes first.

A user draws a box (or circles an object) on the camera image. Before the tracker and
the autopilot see it, the box must be something the autopilot can safely fly on:

- at least half of it lies inside the image (`min_inside`); the part inside is kept;
- that part covers at most a quarter of the image's area (`max_area_share`) and at most
  half its height (`max_height_share`). The distance guard backs off while the target
  fills more than 55 % of the image's height (`AutopilotParams.too_close_height_frac`),
  so a bigger selection would have the drone back away from nothing;
- each side is at least `min_side_px` pixels (a tracker needs some texture).

Also here: how a selection is written in messages (`box_text`), and which simulator
object it matches (`matching_object`). Pure: no clock, no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sketchpilot.drone.api import Frame
from sketchpilot.errors import CommandRejected
from sketchpilot.geometry import BoxPx


@dataclass(frozen=True, slots=True)
class SelectionRules:
    """min_side_px: the smallest side, in pixels (>= 1). max_area_share,
    max_height_share, min_inside: fractions in (0, 1], see the module docstring.

    Raises:
        ValueError: a value out of its range.
    """

    min_side_px: float = 4.0
    max_area_share: float = 0.25
    max_height_share: float = 0.5
    min_inside: float = 0.5

    def __post_init__(self) -> None:
        if not (math.isfinite(self.min_side_px) and self.min_side_px >= 1.0):
            raise ValueError(f"min_side_px must be >= 1, got {self.min_side_px!r}")
        for name in ("max_area_share", "max_height_share", "min_inside"):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 < value <= 1.0):
                raise ValueError(f"{name} must be in (0, 1], got {value!r}")


def check_selection(
    box_px: BoxPx, width_px: int, height_px: int, rules: SelectionRules | None = None
) -> BoxPx:
    """The part of `box_px` inside a `width_px` x `height_px` image, if it can be a target.

    Raises:
        CommandRejected: the box is mostly outside the image, too large or too small;
            the message says which, for the user.
    """
    rules = rules or SelectionRules()
    image = f"the {width_px} x {height_px} camera image"
    inside = box_px.clipped(width_px, height_px)
    if inside is None or inside.area < rules.min_inside * box_px.area:
        raise CommandRejected(
            f"the selection is mostly outside {image}: draw the box around an object you see"
        )
    if (
        inside.area > rules.max_area_share * width_px * height_px
        or inside.h > rules.max_height_share * height_px
    ):
        raise CommandRejected(
            f"the selection is too large to be a target (at most "
            f"{100 * rules.max_area_share:.0f} % of {image} and "
            f"{100 * rules.max_height_share:.0f} % of its height): draw a box around the "
            "object alone, or fly further from it first"
        )
    side = rules.min_side_px
    if inside.w < side or inside.h < side:
        raise CommandRejected(
            f"the selection must cover at least {side:g} x {side:g} px of {image}"
        )
    return inside


def check_on_frame(
    box_px: BoxPx,
    image_size_px: tuple[int, int],
    frame_size_px: tuple[int, int],
    min_side_px: float,
) -> None:
    """Can the tracker start on `box_px`, drawn on an `image_size_px` image, in a frame of
    `frame_size_px` (both (width, height))?

    Raises:
        CommandRejected: an image size that is not the camera's, a box outside the image,
            or a side under `min_side_px`; the message says which, for the user.
    """
    width_px, height_px = image_size_px
    if image_size_px != frame_size_px:
        raise CommandRejected(
            f"the selection was drawn on a {width_px} x {height_px} image, but the camera "
            f"sends {frame_size_px[0]} x {frame_size_px[1]}"
        )
    if not box_px.inside(width_px, height_px):
        raise CommandRejected(
            f"the selection box {box_text(box_px)} is not inside the "
            f"{width_px} x {height_px} camera image"
        )
    if box_px.w < min_side_px or box_px.h < min_side_px:
        raise CommandRejected(
            f"the selection box {box_text(box_px)} is too small: draw at least "
            f"{min_side_px:g} x {min_side_px:g} px around the object"
        )


def box_text(box: BoxPx) -> str:
    """A box for people: (x, y, w x h px)."""
    return f"({box.x:.0f}, {box.y:.0f}, {box.w:.0f} x {box.h:.0f} px)"


def matching_object(frame: Frame, box_px: BoxPx) -> str | None:
    """The simulator object whose true box in `frame` best overlaps the selection (IoU
    >= 0.3); None on a real drone (no ground truth)."""
    truth = frame.truth
    if truth is None:
        return None
    best, best_iou = None, 0.3
    for obj in truth.objects:
        if obj.box_px is not None and obj.visible:
            iou = obj.box_px.iou(box_px)
            if iou >= best_iou:
                best, best_iou = obj.name, iou
    return best
