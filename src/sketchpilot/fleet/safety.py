"""What a node does on its own: without its ground station, and without cmd_vel (pure).

Safety never depends on the network. `GroundWatch` follows the ground stations'
liveliness tokens: when the last one goes (the ground station quit, crashed, or the
network went silent for the Zenoh lease, about 2 s), the node hovers at once (every
stroke and the autopilot stop, as the stop button does), and lands `land_after_s`
later if no ground station has come back by then. A node that has never seen a ground
station does nothing of the kind: it was never flown from one.

`TwistWatchdog` holds the newest cmd_vel: it flies for `timeout_s` after it came, then
expires, and the drone hovers (ardrone_autonomy's semantics; 0.5 s).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from sketchpilot.command import Command

DEFAULT_LAND_AFTER_S = 10.0


class GroundAction(enum.Enum):
    NONE = "none"
    HOVER = "hover"
    LAND = "land"


@dataclass(frozen=True, slots=True)
class GroundWatchParams:
    """land_after_s: seconds of hovering without a ground station before landing (> 0)."""

    land_after_s: float = DEFAULT_LAND_AFTER_S

    def __post_init__(self) -> None:
        value = self.land_after_s
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(f"land_after_s must be a positive number of seconds, got {value!r}")


class GroundWatch:
    """The ground stations present, and the action their absence calls for."""

    def __init__(self, params: GroundWatchParams | None = None) -> None:
        self._params = params or GroundWatchParams()
        self._present: set[str] = set()
        self._ever = False
        self._lost_since_s: float | None = None
        self._landed_for_loss = False

    @property
    def params(self) -> GroundWatchParams:
        return self._params

    @property
    def connected(self) -> bool:
        return bool(self._present)

    @property
    def lost_since_s(self) -> float | None:
        """When the last ground station went (None while one is present, or never seen)."""
        return self._lost_since_s

    def appeared(self, station: str, now_s: float) -> None:
        self._present.add(station)
        self._ever = True
        self._lost_since_s = None
        self._landed_for_loss = False

    def vanished(self, station: str, now_s: float) -> GroundAction:
        """A ground station's token went; HOVER when it was the last one."""
        if station not in self._present:
            return GroundAction.NONE
        self._present.discard(station)
        if self._present:
            return GroundAction.NONE
        self._lost_since_s = now_s
        return GroundAction.HOVER

    def check(self, now_s: float, airborne: bool) -> GroundAction:
        """LAND once, `land_after_s` after the loss, if still alone and airborne."""
        since = self._lost_since_s
        if since is None or self._landed_for_loss or not airborne:
            return GroundAction.NONE
        if now_s - since >= self._params.land_after_s:
            self._landed_for_loss = True
            return GroundAction.LAND
        return GroundAction.NONE


class TwistWatchdog:
    """The newest cmd_vel command, valid for `timeout_s` after it came."""

    def __init__(self, timeout_s: float = 0.5) -> None:
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"timeout_s must be positive, got {timeout_s!r}")
        self._timeout_s = timeout_s
        self._command: Command | None = None
        self._since_s = -math.inf

    def on_twist(self, command: Command, now_s: float) -> None:
        self._command, self._since_s = command, now_s

    def command(self, now_s: float) -> Command | None:
        """The command to fly now; None when none came within `timeout_s` or it is hover."""
        if self._command is None or now_s - self._since_s > self._timeout_s:
            self._command = None
            return None
        return None if self._command.is_hover else self._command
