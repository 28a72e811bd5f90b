"""The joystick condition's participant: a first-time pilot built from published
human-operator models, not from the paper's results.

Each tick the novice looks at the page through `Eyes` (perceptual delay, misjudged
distance: `person.py`) and moves the sticks as a human operator in a compensatory
task does:

- **Operator gain and the crossover model.** For a rate-controlled element (stick ->
  speed, so position ~ K/s) the operator acts as a gain, and the loop crosses over
  near omega_c (McRuer & Jex 1967, IEEE Trans. HFE-8(3)). Trained operators cross over
  at 3-5 rad/s on K/s elements (McRuer & Krendel 1974, AGARDograph 188); a first-time
  pilot is taken at U(1.0, 2.0) rad/s, below that range, and makes no lead
  (anticipation is what training adds: Krendel & McRuer 1960, "A servomechanisms
  approach to skill development", J. Franklin Inst. 269). The gain on each axis is
  omega_c / K_axis, K_axis the speed one full stick gives (read from the page: the
  drone's limits times the speed limit).
- **Neuromuscular lag.** A first-order lag T_N = 0.1 s between intent and stick
  (McRuer et al. 1965, AFFDL-TR-65-15).
- **Remnant.** Observation noise at -20 dB and motor noise at -25 dB of the signal
  variance (Levison, Baron & Kleinman 1969, "A model for human controller remnant",
  IEEE Trans. MMS-10(4)): standard deviations of 10% and 5.6% of the signal, plus a
  small floor so a centred stick still wavers.
- **One axis at a time.** Beginners do not yet coordinate several degrees of freedom
  (Zhai & Milgram 1998, "Quantifying coordination in multiple DOF movement", CHI):
  the novice moves the one axis whose error looks largest against what "good enough"
  means for it, and changing axis costs a choice reaction time, Hick-Hyman's
  RT = a + b log2(n + 1) with a = 0.2 s, b = 0.15 s/bit for n = 4 axes (Hick 1952,
  Hyman 1953), during which the sticks are centred.

The plan is what a participant told about the room does: fly to a spot in front of the
target (on the side the task names), climb or descend to its height, turn to it,
close the distance as judged by eye, centre it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .cockpit import Cockpit, PilotError, View
from .person import Eyes, Perception
from .route import Axis, Goal, face_goal, land_here, place_goal, take_off
from .study import Study, TargetKind

_HICK_A_S = 0.2
_HICK_B_S_BIT = 0.15
_NEUROMUSCULAR_LAG_S = 0.1
_OBSERVATION_NOISE = 0.10
_MOTOR_NOISE = 0.056
_STICK_FLOOR = 0.01
# How long the novice wants a target to look right before moving on.
_SETTLE_S = 1.5
# Looks right for this much longer but not counted by the study panel: move in a little.
_NOT_COUNTED_S = 2.0


@dataclass(frozen=True, slots=True)
class OperatorParams:
    """One novice's control behaviour (sources in the module docstring).

    crossover_rad_s: omega_c. axes: how many axes the novice chooses among.

    Raises:
        ValueError: a parameter outside its range.
    """

    crossover_rad_s: float = 1.5
    axes: int = 4

    def __post_init__(self) -> None:
        if not (math.isfinite(self.crossover_rad_s) and 0.1 <= self.crossover_rad_s <= 10.0):
            raise ValueError(f"crossover_rad_s must be 0.1-10, got {self.crossover_rad_s!r}")
        if not 1 <= self.axes <= 4:
            raise ValueError(f"axes must be 1-4, got {self.axes!r}")

    @property
    def switch_s(self) -> float:
        """The choice reaction time when changing axis (Hick-Hyman)."""
        return _HICK_A_S + _HICK_B_S_BIT * math.log2(self.axes + 1)

    @classmethod
    def draw(cls, rng: np.random.Generator) -> OperatorParams:
        return cls(crossover_rad_s=float(rng.uniform(1.0, 2.0)))


class JoystickNovice:
    """Twin sticks, no assistance, one axis at a time (see the module docstring)."""

    name = "joystick"

    def __init__(
        self,
        rng: np.random.Generator,
        perception: Perception | None = None,
        operator: OperatorParams | None = None,
    ) -> None:
        self._rng = rng
        self.perception = perception or Perception.draw(rng)
        self.operator = operator or OperatorParams.draw(rng)
        self._eyes = Eyes(self.perception, rng)
        self._axis: Axis | None = None
        self._busy_until_s = -1.0
        self._stick = [0.0, 0.0, 0.0, 0.0]

    async def fly(self, study: Study, cockpit: Cockpit, start_xy_m: tuple[float, float]) -> None:
        view = await take_off(cockpit)
        for index, target in enumerate(study.targets):
            if target.kind is TargetKind.TAKEOFF:
                continue
            if target.kind is TargetKind.FACE:
                assert target.object is not None
                goal = place_goal(target, view, start_xy_m)
                view = await self._reach(cockpit, goal, index, final=False)
                view = await self._reach(cockpit, face_goal(target), index, final=True)
            else:
                landing = target.kind is TargetKind.LAND
                goal = place_goal(target, view, start_xy_m)
                view = await self._reach(cockpit, goal, index, final=not landing)
                if target.kind is TargetKind.LAND:
                    view = await land_here(cockpit, index)
        if study.collect is not None:
            # Without a photo button and without a selection there is nothing to collect;
            # the novice circles the object as the study asks, by hand.
            goal = Goal(obj=study.collect.object, distance_m=1.2, orbit=True)
            await self._reach(cockpit, goal, None, final=True)

    async def _reach(
        self, cockpit: Cockpit, goal: Goal, index: int | None, *, final: bool = True
    ) -> View:
        settled_s = 0.0
        while True:
            view = await self._eyes.look(cockpit)
            errors = goal.errors(view, self._eyes)
            if errors is None:
                raise PilotError("the page shows no position")
            good = all(abs(e) <= tol for e, tol in errors.values())
            settled_s = settled_s + cockpit.period_s if good else 0.0
            if (final and cockpit.view().finished(index, settled_s >= _SETTLE_S)) or (
                not final and good
            ):
                self._send(cockpit, view, {}, goal)
                return view
            if final and settled_s >= _SETTLE_S + _NOT_COUNTED_S:
                goal, settled_s = goal.closer(), 0.0  # looks right, not counted: move in
            self._send(cockpit, view, errors, goal)

    def _send(
        self,
        cockpit: Cockpit,
        view: View,
        errors: dict[Axis, tuple[float, float]],
        goal: Goal,
    ) -> None:
        """Move the sticks: the chosen axis only, through the operator's gain, lag and
        noise; the page's `stick` message carries every axis (the others centred)."""
        worst = max(errors, key=lambda a: abs(errors[a][0]) / errors[a][1], default=None)
        if worst is not None and abs(errors[worst][0]) <= errors[worst][1]:
            worst = None
        if goal.orbit and worst is None:
            worst = Axis.RIGHT  # circling: strafe when nothing else needs a hand
            errors = {**errors, Axis.RIGHT: (0.4, 1.0)}
        if worst is not self._axis:
            # A new axis to move: the choice reaction time, sticks centred meanwhile.
            self._axis = worst
            self._busy_until_s = view.time_s + self.operator.switch_s
        want = [0.0, 0.0, 0.0, 0.0]
        if worst is not None and view.time_s >= self._busy_until_s:
            error = errors[worst][0]
            observed = error * (1.0 + _OBSERVATION_NOISE * float(self._rng.standard_normal()))
            want[worst.value] = self.operator.crossover_rad_s * observed / _axis_speed(view, worst)
        alpha = min(1.0, cockpit.period_s / _NEUROMUSCULAR_LAG_S)
        for i in range(4):
            self._stick[i] += alpha * (want[i] - self._stick[i])
            motor = _MOTOR_NOISE * abs(self._stick[i]) + _STICK_FLOOR
            self._stick[i] = max(-1.0, min(1.0, self._stick[i] + motor * _normal(self._rng)))
        forward, right, up, turn = self._stick
        # The page's stick message in Command's signs: roll > 0 left, yaw > 0 left.
        cockpit.sticks(roll=-right, pitch=forward, vz=up, yaw_rate=-turn)


def _normal(rng: np.random.Generator) -> float:
    return float(rng.standard_normal())


def _axis_speed(view: View, axis: Axis) -> float:
    """What one full stick gives on `axis` (m/s, or rad/s for the turn), as the person
    learns in training: the drone's indoor maxima (about 0.7 m/s at full tilt, 0.7 m/s
    climbing, 100 deg/s turning) scaled by the page's speed limit."""
    limit = float(view.state.get("speed_limit", 0.5))
    speed = {
        Axis.FORWARD: 0.7,
        Axis.RIGHT: 0.7,
        Axis.UP: 0.7,
        Axis.TURN: math.radians(100.0),
    }[axis]
    return speed * max(0.05, limit)
