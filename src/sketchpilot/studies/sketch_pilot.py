"""The sketch interface's participant: strokes on the three pads, a box drawn around the
object (when the condition allows it) and the assisted modes.

It flies as the paper's participants flew the SUI: to reach a place it turns with the
yaw pad, climbs with the altitude pad and strokes forward; to face an object it draws a
box around it, so that TRACKING holds yaw and altitude on it, and strokes forward or
back to the distance, sideways to come round to the side the task names (strafing
while the drone keeps the object centred circles it, the paper's use of the mode);
to collect it starts the collector and ORBITs. In a condition without the selection
it faces the object with the pads alone. It sees the page through `Eyes` (delay and
misjudged distance, `person.py`), as the joystick novice does.
"""

from __future__ import annotations

import math

from sketchpilot.sketch import Pad

from .cockpit import Cockpit, View
from .person import Eyes
from .route import Axis, Goal, face_goal, land_here, place_goal, take_off
from .study import Study, Target, TargetKind

# How long a target's conditions must look right to the pilot before it moves on.
_SETTLE_S = 1.5
# A target that looks right for this much longer but the study panel does not count:
# the person moves in a little (they judge distances short, `person.py`).
_NOT_COUNTED_S = 2.0
# Draw the box once the object looks at least this tall (a fraction of the image), and
# never a box under this many pixels a side.
_SELECT_AT_FRAC = 0.08
_MIN_SELECT_PX = 10.0
# Stroke lengths (fractions of the pad) per unit of error, and their caps.
_TURN_GAIN, _TURN_MAX = 0.6, 0.4
_CLIMB_GAIN, _CLIMB_MAX = 0.8, 0.4
_FORWARD_GAIN, _FORWARD_MAX = 0.3, 0.4


def _clamp(value: float, limit: float) -> float:
    return max(-limit, min(limit, value))


class SketchPilot:
    """Strokes, target selection and the assisted modes (see the module docstring).

    selection: whether this condition lets the person draw a box.
    """

    name = "sketch"

    def __init__(self, eyes: Eyes, *, selection: bool = True) -> None:
        self._eyes = eyes
        self.selection = selection

    async def fly(self, study: Study, cockpit: Cockpit, start_xy_m: tuple[float, float]) -> None:
        view = await take_off(cockpit)
        for index, target in enumerate(study.targets):
            if target.kind is TargetKind.TAKEOFF:
                continue
            view = await self._leave_assist(cockpit, cockpit.view())
            goal = place_goal(target, view, start_xy_m)
            if target.kind is TargetKind.FACE:
                if target.approach_deg is not None:
                    view = await self._goto(cockpit, goal, None)
                await self._face(cockpit, target, index)
            else:
                # A landing spot is reached by landing on it: fly there, then land.
                counted = target.hold_s > 0 and target.kind is not TargetKind.LAND
                view = await self._goto(cockpit, goal, index if counted else None)
                if target.kind is TargetKind.LAND:
                    view = await land_here(cockpit, index)
        if study.collect is not None and self.selection:
            await self._collect(cockpit, study.collect.object, study.collect.label)

    async def _leave_assist(self, cockpit: Cockpit, view: View) -> View:
        if view.mode != "MANUAL":
            cockpit.release()
            cockpit.button("stop")
            view = await cockpit.tick()
        return view

    def _steer(self, cockpit: Cockpit, errors: dict[Axis, tuple[float, float]]) -> None:
        """Hold strokes on the pads for the errors the person reads (all pads at once:
        the pads are independent, a finger on each)."""
        turn, turn_ok = errors.get(Axis.TURN, (0.0, 1.0))
        if abs(turn) > turn_ok:
            cockpit.turn(_clamp(_TURN_GAIN * turn, _TURN_MAX))
        else:
            cockpit.release(Pad.YAW)
        up, up_ok = errors.get(Axis.UP, (0.0, 1.0))
        if abs(up) > up_ok:
            cockpit.climb(_clamp(_CLIMB_GAIN * up, _CLIMB_MAX))
        else:
            cockpit.release(Pad.ALTITUDE)
        forward, forward_ok = errors.get(Axis.FORWARD, (0.0, 1.0))
        right, right_ok = errors.get(Axis.RIGHT, (0.0, 1.0))
        forward = _clamp(_FORWARD_GAIN * forward + 0.05 * math.copysign(1, forward), _FORWARD_MAX)
        right = _clamp(_FORWARD_GAIN * right, _FORWARD_MAX)
        move_f = abs(errors.get(Axis.FORWARD, (0.0, 1.0))[0]) > forward_ok
        move_r = abs(errors.get(Axis.RIGHT, (0.0, 1.0))[0]) > right_ok
        if move_f or move_r:
            cockpit.translate(forward if move_f else 0.0, right if move_r else 0.0)
        else:
            cockpit.release(Pad.TRANSLATE)

    async def _goto(self, cockpit: Cockpit, goal: Goal, index: int | None) -> View:
        """Fly to a place; done when there (or when the panel counts the target)."""
        settled_s = 0.0
        while True:
            view = await self._eyes.look(cockpit)
            errors = goal.errors(view, self._eyes)
            if errors is None:
                cockpit.release()
                return view
            there = goal.arrived(view)
            settled_s = settled_s + cockpit.period_s if there else 0.0
            if cockpit.view().finished(index, settled_s >= 0.5 if index is None else False):
                cockpit.release()
                return view
            if there:
                cockpit.release(Pad.TRANSLATE, Pad.YAW)
                up, ok = errors[Axis.UP]
                if abs(up) > ok:
                    cockpit.climb(_clamp(_CLIMB_GAIN * up, _CLIMB_MAX))
                else:
                    cockpit.release(Pad.ALTITUDE)
            else:
                self._steer(cockpit, errors)

    async def _select(self, cockpit: Cockpit, name: str) -> bool:
        """Draw a box around the object once it looks big and central enough; True
        when the flight tracks it."""
        view = cockpit.view()
        seen = view.seen(name, _MIN_SELECT_PX)
        if seen is None or seen.box_px is None:
            return False
        off_x, _ = view.offset(seen.box_px)
        if abs(off_x) > 0.3 or seen.box_px.h < _SELECT_AT_FRAC * view.height_px:
            return False
        cockpit.release()
        cockpit.select(seen.box_px)
        cockpit.button("go")  # after a Stop, a selection waits for Go
        view = await cockpit.tick()
        return view.mode in ("TRACKING", "ORBIT")

    async def _face(self, cockpit: Cockpit, target: Target, index: int | None) -> None:
        """Face the object: with the selection, TRACKING holds yaw and altitude and the
        person strokes forward/back and sideways; without, every pad by hand."""
        goal = face_goal(target)
        settled_s = 0.0
        while True:
            view = await self._eyes.look(cockpit)
            if self.selection and view.mode in ("MANUAL", "LOST"):
                assert target.object is not None
                if await self._select(cockpit, target.object):
                    continue
            errors = goal.errors(view, self._eyes)
            if errors is None:
                settled_s = 0.0
                cockpit.release()
                continue
            if view.mode in ("TRACKING", "ORBIT"):
                errors = {a: e for a, e in errors.items() if a in (Axis.FORWARD, Axis.RIGHT)}
            good = all(abs(e) <= ok for e, ok in errors.values())
            settled_s = settled_s + cockpit.period_s if good else 0.0
            if cockpit.view().finished(index, settled_s >= _SETTLE_S):
                break
            if settled_s >= _SETTLE_S + _NOT_COUNTED_S:
                goal, settled_s = goal.closer(), 0.0  # looks right, not counted: move in
            self._steer(cockpit, errors)
        cockpit.release()

    async def _collect(self, cockpit: Cockpit, name: str, label: str) -> None:
        """Draw the box, start collecting and press Orbit, as the README's first flight
        does: the orbit frames the object itself and circles it all round. When it ends,
        orbit again; when the target was lost, draw the box again first."""
        near = Target(TargetKind.FACE, name, distance_m=1.6, distance_tolerance_m=0.5)
        await self._face(cockpit, near, None)
        cockpit.collect("start", label=label)
        while True:
            cockpit.orbit("start")
            view = await cockpit.tick()
            while view.mode == "ORBIT":
                view = await cockpit.tick()
            if view.mode != "TRACKING":
                await self._face(cockpit, near, None)
