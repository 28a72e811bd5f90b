"""`Command`: the paper's control input u = (roll, pitch, vertical speed, yaw rate).

Sign conventions (REP-103, body frame x forward, y left, z up), defined here once and
mapped to each drone's wire signs in its driver:

========== ================= =============================================
field      positive value    physical meaning
========== ================= =============================================
roll       move left         fraction of the maximum bank angle (+y)
pitch      move forward      fraction of the maximum tilt (nose down, +x)
vz         climb             fraction of the maximum vertical speed (+z)
yaw_rate   turn left         fraction of the maximum yaw rate,
                             counter-clockwise seen from above (+yaw)
========== ================= =============================================

Each field is a dimensionless fraction in [-1, 1]; the drone's configured maxima
(tilt, vertical speed, yaw rate) turn it into physical units.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass


class Axis(enum.StrEnum):
    """One axis of a `Command`; the value is the field's name.

    A `StrEnum`, so an axis is also its field name: `getattr(command, Axis.VZ)` reads
    the field, and sets of axes compare with sets of names.
    """

    ROLL = "roll"
    PITCH = "pitch"
    VZ = "vz"
    YAW_RATE = "yaw_rate"


# The field names in Command's order.
AXES: tuple[str, ...] = tuple(axis.value for axis in Axis)
ALL_AXES: frozenset[Axis] = frozenset(Axis)


def _clip(value: float) -> float:
    return -1.0 if value < -1.0 else 1.0 if value > 1.0 else value


@dataclass(frozen=True, slots=True)
class Command:
    """One control input, each axis a fraction in [-1, 1] (see the module docstring).

    Raises:
        ValueError: an axis is NaN, infinite, not a number, or outside [-1, 1].
    """

    roll: float = 0.0
    pitch: float = 0.0
    vz: float = 0.0
    yaw_rate: float = 0.0

    def __post_init__(self) -> None:
        for name in AXES:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"Command.{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise ValueError(f"Command.{name} must be finite, got {value!r}")
            if not -1.0 <= value <= 1.0:
                raise ValueError(f"Command.{name} must be in [-1, 1], got {value!r}")
            object.__setattr__(self, name, float(value))

    @classmethod
    def hover(cls) -> Command:
        """The zero command: hold position."""
        return cls()

    @classmethod
    def clamped(
        cls, roll: float = 0.0, pitch: float = 0.0, vz: float = 0.0, yaw_rate: float = 0.0
    ) -> Command:
        """Build a command, clipping each axis into [-1, 1].

        Raises:
            ValueError: an axis is NaN or not a number (there is no safe value to clip it to).
        """
        values = (roll, pitch, vz, yaw_rate)
        for name, value in zip(AXES, values, strict=True):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"Command.{name} must be a number, got {value!r}")
            if math.isnan(value):
                raise ValueError(f"Command.{name} must not be NaN")
        return cls(*(_clip(float(v)) for v in values))

    @property
    def is_hover(self) -> bool:
        return self.roll == 0.0 and self.pitch == 0.0 and self.vz == 0.0 and self.yaw_rate == 0.0

    def replace(self, **axes: float) -> Command:
        """A copy with some axes changed (validated like the constructor)."""
        values = {name: getattr(self, name) for name in AXES}
        for name, value in axes.items():
            if name not in values:
                raise ValueError(f"unknown Command axis {name!r}; axes are {AXES}")
            values[name] = value
        return Command(**values)

    def as_tuple(self) -> tuple[float, float, float, float]:
        return (self.roll, self.pitch, self.vz, self.yaw_rate)


@dataclass(frozen=True, slots=True)
class PartialCommand:
    """A command for some axes only: None means "not mine, leave it to someone else".

    The arbiter merges partial commands by axis in priority order (safety > pilot on the
    axes the mode leaves to the pilot > autopilot > hover). Values follow `Command`'s
    signs and range.
    """

    roll: float | None = None
    pitch: float | None = None
    vz: float | None = None
    yaw_rate: float | None = None

    def __post_init__(self) -> None:
        # Validate the given axes exactly as Command does.
        Command(*(0.0 if v is None else v for v in self.as_tuple()))

    def as_tuple(self) -> tuple[float | None, float | None, float | None, float | None]:
        return (self.roll, self.pitch, self.vz, self.yaw_rate)

    def over(self, base: Command) -> Command:
        """`base` with this command's axes laid over it."""
        values = [
            b if v is None else v for v, b in zip(self.as_tuple(), base.as_tuple(), strict=True)
        ]
        return Command(*values)
