"""The 100 Hz control loop, and the seam where semi-autonomous flight plugs in.

Every tick (`rate_hz`, 100 by default as in the paper) the loop asks the `Arbiter` for
one merged `Command` and calls `drone.send(command)`. It never awaits I/O: `send` only
sets the command the driver resends, and the assist's `autopilot_command` is a pure,
fast call. Ticks are scheduled on an absolute grid of the injected `Clock`
(`start + k / rate_hz`), so the loop runs on `WallClock`, `SimClock` (faster than real
time) and `FakeClock` alike; the lateness of each tick (how long after its deadline it
ran) is measured, and a tick that is more than one period late skips the missed ticks
rather than bursting to catch up.

The seam for semi-autonomous flight
-----------------------------------
Everything the modes (tracking, orbit, the PD autopilot, dataset collection) need is
the `Assist` protocol below; the loop and the web server use nothing else, so an
implementation plugs in by being passed as `assist=` to `ControlLoop` (and through it
to the web server), without changes here.

- `autopilot_command(now_s)`: the autopilot's `PartialCommand` for this tick (None on
  the axes it does not command, or None for no autopilot now). Called at 100 Hz from
  the loop; it must not block. An exception is logged and flies hover on the
  autopilot's axes for that tick.
- `pilot_axes()`: the axes the current mode leaves to the pilot (all four in MANUAL;
  for example roll and pitch while tracking locks yaw and altitude). Pilot strokes on
  other axes are ignored.
- `steering`: True while the autopilot flies (TRACKING, ORBIT); False in MANUAL and
  while its axes only hold a hover of their own (LOST). It labels each tick's
  `Decision` (autopilot or safety).
- `select_target(box_px, image_size_px, now_s)`: a user drew a box (or circled an
  object; the server has already turned the circle into its enclosing box and checked
  it lies inside the image). The newest selection wins.
- `stop(now_s)` and `go(now_s)`: the stop and go buttons (stop also comes with land
  and emergency). The arbiter suspends the autopilot between stop and go by itself
  (the web server also ends a stop on a new selection, an orbit or a take-off); these
  calls let the assist leave or resume its mode.
- `status()`: an `AssistStatus` for the state message: `mode` (the mode's name:
  "MANUAL", "TRACKING", "ORBIT", "LOST"), `track` (None or the newest `TrackStatus`,
  which also drives the per-frame overlay messages), `warnings` (short texts shown to
  the user, such as "target too close") and `collection` (None or a
  `CollectionStatus`).

Orbit and dataset collection are a second, optional protocol, `AssistExtras`.

With no assist (`assist=None`) the mode is MANUAL, `track` and `collection` are None,
and the pilot has all four axes.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Protocol

from sketchpilot.clock import Clock
from sketchpilot.command import ALL_AXES, Axis, Command, PartialCommand
from sketchpilot.control.arbiter import Arbiter
from sketchpilot.control.autopilot import OrbitPlan
from sketchpilot.control.decision import decide
from sketchpilot.control.orbit import OrbitStatus
from sketchpilot.drone.api import Drone
from sketchpilot.errors import SketchpilotError
from sketchpilot.events import Decision, Source
from sketchpilot.geometry import BoxPx

log = logging.getLogger(__name__)

MANUAL = "MANUAL"


@dataclass(frozen=True, slots=True)
class TrackStatus:
    """The tracker's newest result: frame it was computed on, box, PSR, believed on
    target, and held (followed, not ok: `TrackResult.held`)."""

    frame_id: int
    box_px: BoxPx
    psr: float
    ok: bool
    held: bool = False

    def __post_init__(self) -> None:
        if not math.isfinite(self.psr):
            raise ValueError(f"psr must be finite, got {self.psr!r}")


@dataclass(frozen=True, slots=True)
class CollectionStatus:
    """Dataset collection: whether it runs, images kept and rejected, where they go, and
    the view coverage of the images kept so far (share of the 36 sides, 0-1)."""

    active: bool
    images_kept: int = 0
    images_rejected: int = 0
    directory: str | None = None
    coverage: float = 0.0

    def __post_init__(self) -> None:
        if self.images_kept < 0 or self.images_rejected < 0:
            raise ValueError("image counts must not be negative")


@dataclass(frozen=True, slots=True)
class AssistStatus:
    """What the assist reports for the state message (see the module docstring).
    no_target: the assist holds no target (none selected, or it was let go: the search
    gave up, tracking failed), so the page stops drawing the selection."""

    mode: str = MANUAL
    track: TrackStatus | None = None
    warnings: tuple[str, ...] = ()
    collection: CollectionStatus | None = None
    orbit: OrbitStatus | None = None
    no_target: bool = False

    def __post_init__(self) -> None:
        if not self.mode or not self.mode.isidentifier():
            raise ValueError(f"mode must be a name such as 'MANUAL', got {self.mode!r}")


class Assist(Protocol):
    """Semi-autonomous flight, as the loop and the web server see it."""

    def autopilot_command(self, now_s: float) -> PartialCommand | None: ...

    def pilot_axes(self) -> frozenset[Axis]: ...

    @property
    def steering(self) -> bool: ...

    def select_target(
        self, box_px: BoxPx, image_size_px: tuple[int, int], now_s: float
    ) -> None: ...

    def stop(self, now_s: float) -> None: ...

    def go(self, now_s: float) -> None: ...

    def status(self) -> AssistStatus: ...


class AssistExtras(Protocol):
    """Beyond the paper, when the assist offers them: orbit and dataset collection.

    The web server forwards the page's orbit and collect requests to this (Flight
    implements it); without it the page says these are not available.
    """

    def start_orbit(self, plan: OrbitPlan, now_s: float) -> None: ...

    def stop_orbit(self, now_s: float) -> None: ...

    def start_collection(self, name: str, label: str) -> None: ...

    def stop_collection(self) -> None: ...


@dataclass(slots=True)
class LatenessStats:
    """Tick lateness in seconds: the newest `capacity` samples, and counters."""

    capacity: int = 1000  # the last 10 s at 100 Hz
    ticks: int = 0
    skipped_ticks: int = 0
    samples_s: list[float] = field(default_factory=list)
    _next: int = 0

    def add(self, lateness_s: float) -> None:
        self.ticks += 1
        if len(self.samples_s) < self.capacity:
            self.samples_s.append(lateness_s)
        else:
            self.samples_s[self._next] = lateness_s
            self._next = (self._next + 1) % self.capacity

    def percentile_s(self, q: float) -> float:
        """The q-th percentile (0-100) of the kept samples; 0 when there are none."""
        if not 0.0 <= q <= 100.0:
            raise ValueError(f"percentile must be in [0, 100], got {q}")
        if not self.samples_s:
            return 0.0
        ordered = sorted(self.samples_s)
        index = min(len(ordered) - 1, math.ceil(q / 100.0 * len(ordered)) - 1)
        return ordered[max(0, index)]

    def reset(self) -> None:
        self.ticks = self.skipped_ticks = self._next = 0
        self.samples_s.clear()


class ControlLoop:
    """Merge and send one command per tick; see the module docstring."""

    def __init__(
        self,
        drone: Drone,
        arbiter: Arbiter,
        clock: Clock,
        *,
        rate_hz: float = 100.0,
        assist: Assist | None = None,
        on_decision: Callable[[Decision], None] | None = None,
    ) -> None:
        if not (math.isfinite(rate_hz) and 1.0 <= rate_hz <= 1000.0):
            raise ValueError(f"control rate must be 1-1000 Hz, got {rate_hz!r}")
        self._drone = drone
        self._arbiter = arbiter
        self._clock = clock
        self._period_s = 1.0 / rate_hz
        self.assist = assist
        self._on_decision = on_decision
        self.lateness = LatenessStats()
        self.last_decision = Decision(
            clock.now_s(), Command.hover(), (Source.HOVER,) * 4, Source.HOVER
        )
        self._assist_failing = False
        self._send_failing = False

    @property
    def period_s(self) -> float:
        return self._period_s

    @property
    def last_command(self) -> Command:
        return self.last_decision.command

    def tick(self, now_s: float) -> Command:
        """Merge and send the command for `now_s` (one tick, without waiting); the
        decision goes to `on_decision`."""
        autopilot: PartialCommand | None = None
        pilot_axes: frozenset[Axis] = ALL_AXES
        steering = False
        if self.assist is not None:
            # The one place where a failing assist is caught: its axes hover this tick.
            try:
                autopilot = self.assist.autopilot_command(now_s)
                pilot_axes = self.assist.pilot_axes()
                steering = self.assist.steering
                self._assist_failing = False
            except Exception:
                if not self._assist_failing:
                    log.exception("the autopilot failed; hovering on its axes")
                self._assist_failing = True
                autopilot, pilot_axes, steering = None, ALL_AXES, False
        decision = decide(self._arbiter, now_s, autopilot, pilot_axes, steering=steering)
        self._drone.send(decision.command)
        self.last_decision = decision
        if self._on_decision is not None:
            self._on_decision(decision)
        return decision.command

    async def run(self) -> None:
        """Tick forever on the clock's grid (cancel to stop; the drone's own timeout hovers)."""
        next_s = self._clock.now_s()
        while True:
            await self._clock.sleep_until(next_s)
            now_s = self._clock.now_s()
            self.lateness.add(max(0.0, now_s - next_s))
            try:
                self.tick(now_s)
            except SketchpilotError as exc:
                # The drone refused or lost the link: keep ticking (the driver hovers on
                # its own command timeout) and say so once, not 100 times a second.
                if not self._send_failing:
                    log.error("sending the command failed: %s", exc)
                self._send_failing = True
            else:
                self._send_failing = False
            next_s += self._period_s
            if next_s <= now_s:
                # Late by a period or more: skip to the first grid point after now.
                missed = math.floor((now_s - next_s) / self._period_s + 1e-9) + 1
                self.lateness.skipped_ticks += missed
                next_s += missed * self._period_s
