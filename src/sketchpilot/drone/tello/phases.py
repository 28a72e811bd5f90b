"""`FlightPhases`: a Tello's flight phase as its client can know it, sans-I/O.

The state string says nothing of the flight phase (SDK 2.0 user guide, "Tello State"),
so the phase follows the commands and their outcomes, and is corrected by the heights:

- ``takeoff`` sent: TAKING_OFF; its ``ok``: HOVERING; its failure: LANDED again.
- ``land`` sent: LANDING; its ``ok``: LANDED; its failure: HOVERING (still up).
- sticks flown: FLYING, or HOVERING for ``rc 0 0 0 0``; ``emergency``: EMERGENCY until
  a reset (a Tello needs nothing sent to take off again).
- A drone that was flying or landing and reports h = 0 with the downward distance
  sensor at its resting value (10 cm, its minimum) for `_PHASE_SAMPLES` samples in a
  row has landed: by itself (the 15 s auto-land, a low battery), or its ``ok`` was lost.
- A landed one that reports 30 cm or more for as many samples is in the air: its
  take-off reply was lost, or this client is new and found the drone flying (a
  restarted ground station).
- A take-off or landing still unanswered at its next send time (`unanswered`): LOST
  (send it again) when the drone never moved, DONE when it is there (in the air, on
  the ground: its ``ok`` was lost), WAIT when it is under way (a landing coming down).

`TelloSession` owns one and steps it; nothing here reads a clock or a socket.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

from sketchpilot.drone.api import DroneState
from sketchpilot.drone.tello.commands import Verb
from sketchpilot.drone.tello.state import TelloState
from sketchpilot.errors import CommandRejected, SketchpilotError

# On the ground the downward distance sensor reads its minimum, 10 cm (SDK state notes).
_ON_GROUND_TOF_M = 0.1
# Heights that say "in the air" whatever the replies said; samples in a row to believe it.
_IN_AIR_HEIGHT_M = 0.3
_PHASE_SAMPLES = 3

_UP_OR_LANDING = (DroneState.FLYING, DroneState.HOVERING, DroneState.LANDING)
# A landing that came this much lower since it was sent is under way.
_DESCENT_M = 0.1


class Unanswered(enum.Enum):
    LOST = "lost"
    DONE = "done"
    WAIT = "wait"


@dataclass(frozen=True, slots=True)
class PhaseChanged:
    """The flight phase became `phase`; `why` says so for a log, `error` is the failure
    of the take-off or landing that caused it, if any."""

    phase: DroneState
    why: str
    error: SketchpilotError | None = None


class FlightPhases:
    """The phase machine (module docstring); `phase` is the newest phase."""

    def __init__(self, phase: DroneState = DroneState.LANDED) -> None:
        self.phase = phase
        self.height_m = 0.0
        """The newest height reported (0 before any)."""
        self.owed: Verb | None = None
        """A landing or emergency stop asked while the drone could not be reached: the
        session sends it first once the drone answers again."""
        self._ground_samples = 0
        self._air_samples = 0

    # -- what the client does --------------------------------------------------

    def check_takeoff(self) -> None:
        """Raises CommandRejected: already in the air, or landing."""
        if self.phase.airborne or self.phase is DroneState.LANDING:
            raise CommandRejected(f"cannot take off while {self.phase.value}")

    def takeoff_sent(self) -> None:
        self.phase = DroneState.TAKING_OFF
        self._ground_samples = 0

    def can_land(self) -> bool:
        """Only a drone taking off, flying or hovering lands (after an emergency stop
        the motors are already off)."""
        return self.phase.airborne

    def land_sent(self) -> None:
        self.phase = DroneState.LANDING

    def can_fly(self) -> bool:
        """Sticks are flown when flying or hovering (not during a take-off)."""
        return self.phase in (DroneState.FLYING, DroneState.HOVERING)

    def flown(self, hover: bool) -> None:
        if self.can_fly():
            self.phase = DroneState.HOVERING if hover else DroneState.FLYING

    def emergency(self) -> None:
        self.phase = DroneState.EMERGENCY

    def reset(self) -> None:
        if self.phase in (DroneState.EMERGENCY, DroneState.CRASHED):
            self.phase = DroneState.LANDED

    def unanswered(self, verb: Verb, sent_height_m: float) -> Unanswered:
        """What became of a take-off or landing sent at `sent_height_m` and still not
        answered (module docstring)."""
        on_ground = self._ground_samples >= _PHASE_SAMPLES
        in_air = self._air_samples >= _PHASE_SAMPLES
        if verb is Verb.TAKEOFF:
            return Unanswered.DONE if in_air else Unanswered.LOST if on_ground else Unanswered.WAIT
        if on_ground:
            return Unanswered.DONE
        descending = self.height_m < sent_height_m - _DESCENT_M
        return Unanswered.WAIT if descending else Unanswered.LOST

    # -- what the drone says ---------------------------------------------------------

    def on_outcome(self, verb: Verb, error: SketchpilotError | None) -> PhaseChanged | None:
        """A take-off or landing was answered (`error` None: ``ok``). An outcome that
        comes after the phase moved on (an emergency, the heights) changes nothing."""
        if verb is Verb.TAKEOFF and self.phase is DroneState.TAKING_OFF:
            if error is None:
                return self._become(DroneState.HOVERING, "the take-off is done")
            return self._become(DroneState.LANDED, f"take-off failed: {error}", error)
        if verb is Verb.LAND and self.phase is DroneState.LANDING:
            if error is None:
                return self._become(DroneState.LANDED, "landed")
            return self._become(DroneState.HOVERING, f"landing failed: {error}", error)
        return None

    def on_state(self, state: TelloState) -> PhaseChanged | None:
        """One state sample: the heights correct the phase (module docstring)."""
        self.height_m = state.height_m
        on_ground = state.height_m <= 0.0 and state.tof_m <= _ON_GROUND_TOF_M
        in_air = state.height_m >= _IN_AIR_HEIGHT_M
        self._ground_samples = self._ground_samples + 1 if on_ground else 0
        self._air_samples = self._air_samples + 1 if in_air else 0
        if self.phase in _UP_OR_LANDING and self._ground_samples >= _PHASE_SAMPLES:
            return self._become(DroneState.LANDED, "the Tello is on the ground")
        if self.phase is DroneState.LANDED and self._air_samples >= _PHASE_SAMPLES:
            return self._become(DroneState.HOVERING, "the Tello is in the air")
        return None

    def _become(
        self, phase: DroneState, why: str, error: SketchpilotError | None = None
    ) -> PhaseChanged:
        self.phase = phase
        return PhaseChanged(phase, why, error)
