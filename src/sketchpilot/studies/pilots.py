"""The scripted pilots of a study: a person at the page, two ways of flying.

- `SketchPilot` flies as the paper's participants flew the sketch interface: strokes on
  the movement, turn and altitude pads, a box drawn around the object on the camera
  view, and the assisted modes (TRACKING holds yaw and altitude on the object while the
  pilot strokes forward; the distance guard keeps it from flying into it; ORBIT circles
  it while the collector keeps images).
- `JoystickPilot` flies as a joystick user does: continuous stick commands on every axis
  at once (the page's `stick` message), no selection and no assistance, with a
  person's reaction delay and noisy, overshooting corrections (its random numbers come
  from the run's seed).

Both see what a person sees (the objects in the camera view, the page's state) and
know the room as a participant told about it would: where the objects are and where
they started. They judge how far an object is by eye; the script reads that distance
from the simulator's ground truth.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Protocol

import numpy as np

from sketchpilot.sim.truth import ObjectTruth
from sketchpilot.sketch import Pad

from .cockpit import Cockpit, PilotError, View
from .study import Study, Target, TargetKind

PILOTS = ("sketch", "joystick")
# How long a target's conditions must look right to the pilot before it moves on.
_SETTLE_S = 1.5
_FLY_ALTITUDE_M = 1.1
# The smallest box worth drawing (the flight refuses boxes under 8 px a side).
_MIN_SELECT_PX = 10.0


def _wrap(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2 * math.pi) - math.pi


def _clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


class Pilot(Protocol):
    name: str

    async def fly(self, study: Study, cockpit: Cockpit, start_xy_m: tuple[float, float]) -> None:
        """Fly the study until it is done (the runner ends the run: cancel)."""
        ...


def make_pilot(name: str, seed: int) -> Pilot:
    """The pilot called `name` (see PILOTS), its randomness from `seed`.

    Raises:
        ValueError: an unknown pilot.
    """
    if name == "sketch":
        return SketchPilot()
    if name == "joystick":
        # Each seed is another participant: reaction time and boldness (how hard the
        # sticks are pushed, and so how far corrections overshoot) vary, as they did
        # between the paper's novices and expert gamers.
        rng = np.random.default_rng(seed)
        delay_s = float(rng.uniform(0.3, 0.6))
        return JoystickPilot(rng, delay_s=delay_s, boldness=float(rng.uniform(1.0, 1.8)))
    raise ValueError(f"unknown pilot {name!r}: choose one of {', '.join(PILOTS)}")


async def take_off(cockpit: Cockpit) -> View:
    """Press take off and wait until the drone flies."""
    cockpit.button("takeoff")
    for _ in range(int(20 / cockpit.period_s)):
        view = await cockpit.tick()
        if view.drone_state in ("hovering", "flying"):
            return view
        if view.drone_state in ("crashed", "emergency"):
            break
    raise PilotError(f"the drone did not take off (it is {cockpit.view().drone_state})")


def _target_object(view: View, name: str) -> ObjectTruth:
    if view.truth is None:
        raise PilotError("the camera shows nothing yet")
    return view.truth.object(name)


class SketchPilot:
    """Strokes, target selection and the assisted modes (see the module docstring)."""

    name = "sketch"
    # Draw the box once the object looks at least this tall (a fraction of the image).
    select_at_frac = 0.08
    orbit_speed_deg_s = 12.0

    async def fly(self, study: Study, cockpit: Cockpit, start_xy_m: tuple[float, float]) -> None:
        await take_off(cockpit)
        for index, target in enumerate(study.targets):
            if target.kind is TargetKind.FACE:
                assert target.object is not None
                await self._select(cockpit, target.object, target.distance_m + 0.8)
                await self._face(cockpit, target, index)
            else:
                await self._return(cockpit, start_xy_m, index)
        if study.collect is not None:
            await self._collect(cockpit, study.collect.object, study.collect.label)

    async def _leave_assist(self, cockpit: Cockpit, view: View) -> View:
        if view.mode != "MANUAL":
            cockpit.release()
            cockpit.button("stop")
            view = await cockpit.tick()
        return view

    async def _select(self, cockpit: Cockpit, name: str, near_m: float) -> None:
        """Turn to the object, fly towards it by hand and draw a box around it."""
        view = await self._leave_assist(cockpit, cockpit.view())
        while True:
            obj = _target_object(view, name)
            pose = view.pose
            seen = view.seen(name, _MIN_SELECT_PX)
            if seen is not None and seen.box_px is not None:
                off_x, _ = view.offset(seen.box_px)
                big = seen.box_px.h >= self.select_at_frac * view.height_px
                if abs(off_x) < 0.3 and (big or seen.distance_m <= near_m):
                    cockpit.release()
                    cockpit.select(seen.box_px)
                    view = await cockpit.tick()
                    if view.mode in ("TRACKING", "ORBIT"):
                        return
                    continue
            if pose is not None:
                heading_error = _wrap(obj.bearing_rad - pose[3])
                cockpit.turn(_clamp(-0.6 * heading_error, 0.4))
                cockpit.climb(_clamp(0.8 * (_fly_height(obj) - pose[2]), 0.4))
                if abs(heading_error) < 0.3 and obj.distance_m > near_m:
                    cockpit.translate(_clamp(0.3 * (obj.distance_m - near_m) + 0.1, 0.4), 0.0)
                else:
                    cockpit.release(Pad.TRANSLATE)
            view = await cockpit.tick()

    async def _face(self, cockpit: Cockpit, target: Target, index: int | None = None) -> None:
        """Tracking holds yaw and altitude; stroke forward or back to the distance."""
        assert target.object is not None
        settled_s = 0.0
        last_m: float | None = None
        view = cockpit.view()
        while not view.finished(index, settled_s >= _SETTLE_S):
            seen = view.seen(target.object)
            if view.mode in ("MANUAL", "LOST") and seen is not None and seen.box_px is not None:
                cockpit.select(seen.box_px)  # lost it: draw the box again
            if seen is None or seen.box_px is None:
                cockpit.release(Pad.TRANSLATE)
                settled_s = 0.0
                view = await cockpit.tick()
                continue
            error_m = seen.distance_m - target.distance_m
            rate_m_s = 0.0 if last_m is None else (seen.distance_m - last_m) / cockpit.period_s
            last_m = seen.distance_m
            forward = _clamp(0.35 * error_m + 0.25 * rate_m_s, 0.3)
            if abs(forward) < 0.06:
                cockpit.release(Pad.TRANSLATE)
            else:
                cockpit.translate(forward, 0.0)
            off_x, off_y = view.offset(seen.box_px)
            good = abs(error_m) < 0.3 and max(abs(off_x), abs(off_y)) < 0.1
            settled_s = settled_s + cockpit.period_s if good else 0.0
            view = await cockpit.tick()
        cockpit.release()

    async def _return(
        self, cockpit: Cockpit, start_xy_m: tuple[float, float], index: int | None = None
    ) -> None:
        """Turn towards the start, fly over it, hover there."""
        view = await self._leave_assist(cockpit, cockpit.view())
        settled_s = 0.0
        while not view.finished(index, settled_s >= _SETTLE_S):
            pose = view.pose
            if pose is None:
                raise PilotError("the page shows no position to fly back by")
            dx, dy = start_xy_m[0] - pose[0], start_xy_m[1] - pose[1]
            distance_m = math.hypot(dx, dy)
            cockpit.climb(_clamp(0.8 * (_FLY_ALTITUDE_M - pose[2]), 0.4))
            if distance_m < 0.25:
                cockpit.release(Pad.TRANSLATE, Pad.YAW)
                settled_s += cockpit.period_s
            else:
                settled_s = 0.0
                heading_error = _wrap(math.atan2(dy, dx) - pose[3])
                cockpit.turn(_clamp(-0.6 * heading_error, 0.4))
                if abs(heading_error) < 0.35:
                    cockpit.translate(_clamp(0.3 * distance_m + 0.05, 0.4), 0.0)
                else:
                    cockpit.release(Pad.TRANSLATE)
            view = await cockpit.tick()
        cockpit.release()

    async def _collect(self, cockpit: Cockpit, name: str, label: str) -> None:
        """Select the object, come to about 1 m, start collecting and orbit it, a
        quarter turn at a time, correcting the distance in between as a person would."""
        want = Target(TargetKind.FACE, name, distance_m=1.0)
        await self._select(cockpit, name, 1.8)
        await self._face(cockpit, want)
        cockpit.collect("start", label=label)
        while True:
            cockpit.orbit("start", speed_deg_s=self.orbit_speed_deg_s, angle_deg=90.0)
            view = await cockpit.tick()
            while view.mode == "ORBIT":
                seen = view.seen(name)
                if seen is not None and not 0.7 < seen.distance_m < 1.4:
                    cockpit.orbit("stop")  # drifting: stop and fix the distance
                view = await cockpit.tick()
            if view.mode != "TRACKING":
                await self._select(cockpit, name, 1.8)
            await self._face(cockpit, want)


def _fly_height(obj: ObjectTruth) -> float:
    """The height to fly at to see the object well: its own, within the room's limits."""
    return min(2.3, max(0.8, obj.position_m[2]))


class JoystickPilot:
    """Continuous sticks on every axis, no assistance (see the module docstring).

    rng: the person's noise. delay_s: reaction time. boldness: how hard the person
    pushes the sticks for a given error (1: the script's nominal gains). gain_spread:
    how much each correction over- or undershoots (a fraction). jitter: noise on each
    stick.

    Raises:
        ValueError: a parameter out of its range.
    """

    name = "joystick"

    def __init__(
        self,
        rng: np.random.Generator,
        *,
        delay_s: float = 0.4,
        boldness: float = 1.0,
        gain_spread: float = 0.5,
        jitter: float = 0.08,
    ) -> None:
        for name, value, low, high in (
            ("delay_s", delay_s, 0.0, 2.0),
            ("boldness", boldness, 0.1, 3.0),
            ("gain_spread", gain_spread, 0.0, 2.0),
            ("jitter", jitter, 0.0, 0.5),
        ):
            if not (math.isfinite(value) and low <= value <= high):
                raise ValueError(f"joystick {name} must be in [{low:g}, {high:g}], got {value!r}")
        self._boldness = boldness
        self._rng = rng
        self._delay_s = delay_s
        self._gain_spread = gain_spread
        self._jitter = jitter
        self._seen: deque[View] = deque()

    def _noisy(self, value: float, limit: float) -> float:
        gain = self._boldness * (1.0 + self._gain_spread * float(self._rng.standard_normal()))
        return _clamp(
            value * max(0.2, gain) + self._jitter * float(self._rng.standard_normal()), limit
        )

    async def _look(self, cockpit: Cockpit) -> View:
        """One turn; returns what the person had seen `delay_s` ago (its reaction)."""
        self._seen.append(await cockpit.tick())
        while len(self._seen) > 1 and self._seen[-1].time_s - self._seen[0].time_s > self._delay_s:
            self._seen.popleft()
        return self._seen[0]

    def _sticks(
        self, cockpit: Cockpit, forward: float, right: float, up: float, turn: float
    ) -> None:
        # The page's `stick` message: every axis at once, in any direction. The server
        # scales the sticks by its speed limit (0.5 by default), as it caps strokes.
        cockpit.sticks(
            roll=-2.0 * self._noisy(right, 0.5),
            pitch=2.0 * self._noisy(forward, 0.5),
            vz=2.0 * self._noisy(up, 0.5),
            yaw_rate=-2.0 * self._noisy(turn, 0.5),
        )

    async def fly(self, study: Study, cockpit: Cockpit, start_xy_m: tuple[float, float]) -> None:
        await take_off(cockpit)
        for index, target in enumerate(study.targets):
            if target.kind is TargetKind.FACE:
                assert target.object is not None
                await self._face(cockpit, target.object, target.distance_m, index)
            else:
                await self._return(cockpit, start_xy_m, index)
        if study.collect is not None:
            await self._circle(cockpit, study.collect.object)

    async def _face(self, cockpit: Cockpit, name: str, distance_m: float, index: int) -> None:
        settled_s = 0.0
        while not cockpit.view().finished(index, settled_s >= _SETTLE_S):
            view = await self._look(cockpit)
            pose = view.pose
            obj = _target_object(view, name)
            if pose is None:
                raise PilotError("the page shows no position")
            seen = view.seen(name)
            if seen is None or seen.box_px is None:
                heading_error = _wrap(obj.bearing_rad - pose[3])
                self._sticks(cockpit, 0.0, 0.0, 0.8 * (_fly_height(obj) - pose[2]),
                             -0.8 * heading_error)  # fmt: skip
                settled_s = 0.0
                continue
            off_x, off_y = view.offset(seen.box_px)
            error_m = seen.distance_m - distance_m
            forward = 0.7 * error_m if abs(off_x) < 0.2 else 0.0
            self._sticks(cockpit, forward, 0.0, -2.2 * off_y, 2.2 * off_x)
            good = abs(error_m) < 0.3 and max(abs(off_x), abs(off_y)) < 0.1
            settled_s = settled_s + cockpit.period_s if good else 0.0
        cockpit.release()

    async def _return(self, cockpit: Cockpit, start_xy_m: tuple[float, float], index: int) -> None:
        settled_s = 0.0
        while not cockpit.view().finished(index, settled_s >= _SETTLE_S):
            view = await self._look(cockpit)
            pose = view.pose
            if pose is None:
                raise PilotError("the page shows no position to fly back by")
            dx, dy = start_xy_m[0] - pose[0], start_xy_m[1] - pose[1]
            distance_m = math.hypot(dx, dy)
            heading_error = _wrap(math.atan2(dy, dx) - pose[3])
            forward = 0.4 * distance_m if abs(heading_error) < 0.5 else 0.0
            self._sticks(
                cockpit, forward, 0.0, 0.8 * (_FLY_ALTITUDE_M - pose[2]), -0.8 * heading_error
            )
            settled_s = settled_s + cockpit.period_s if distance_m < 0.3 else 0.0
        cockpit.release()

    async def _circle(self, cockpit: Cockpit, name: str) -> None:
        """Fly around the object by hand, strafing and turning to keep it in view (the
        collector keeps images only of a tracked target, so a joystick collects none)."""
        while True:
            view = await self._look(cockpit)
            pose = view.pose
            obj = _target_object(view, name)
            if pose is None:
                raise PilotError("the page shows no position")
            heading_error = _wrap(obj.bearing_rad - pose[3])
            forward = 0.4 * (obj.distance_m - 1.2) if abs(heading_error) < 0.3 else 0.0
            self._sticks(
                cockpit, forward, 0.25, 0.8 * (_fly_height(obj) - pose[2]), -1.0 * heading_error
            )
