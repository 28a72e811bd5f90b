"""The scripted participants of a study: a person at the page, two ways of flying.

- `SketchPilot` (sketch_pilot.py) flies the sketch interface: strokes on the pads, a
  box drawn around the object when the condition allows it, the assisted modes.
- `JoystickNovice` (novice.py) flies the joystick condition: twin sticks, no
  selection, no assistance, built from published human-operator models.

Both see the page through the same eyes (person.py: a perceptual delay and a
misjudged distance from the camera image), drawn for each participant from the run's
seed, so that many seeds are many participants and the conditions differ only in the
interface. They know the room as a participant told about it would (where the objects
and the start are); how far an object is they judge by eye.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from .cockpit import Cockpit
from .novice import JoystickNovice
from .person import Eyes, Perception
from .sketch_pilot import SketchPilot
from .study import Condition, Interface, Study

PILOTS = ("sketch", "joystick")


class Pilot(Protocol):
    name: str

    async def fly(self, study: Study, cockpit: Cockpit, start_xy_m: tuple[float, float]) -> None:
        """Fly the study until it is done (the runner ends the run: cancel)."""
        ...


def pilot_for(condition: Condition) -> str:
    """The scripted pilot that flies a condition's interface."""
    return "joystick" if condition.interface is Interface.JOYSTICK else "sketch"


def make_pilot(name: str, seed: int, *, selection: bool = True, ideal: bool = False) -> Pilot:
    """The pilot called `name` (see PILOTS) as participant number `seed`.

    selection: the condition lets the sketch pilot draw boxes. ideal: no perceptual
    delay and no misjudged distance (the system's own regression tests).

    Raises:
        ValueError: an unknown pilot.
    """
    rng = np.random.default_rng(seed)
    perception = Perception.ideal() if ideal else Perception.draw(rng)
    if name == "sketch":
        return SketchPilot(Eyes(perception, rng), selection=selection)
    if name == "joystick":
        return JoystickNovice(rng, perception)
    raise ValueError(f"unknown pilot {name!r}: choose one of {', '.join(PILOTS)}")
