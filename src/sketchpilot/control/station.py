"""`Station`: one drone's flight core, which every front end drives.

It owns the `Arbiter`, the 100 Hz `ControlLoop`, the `Flight` (tracker, modes,
autopilot, collector) and the safety buttons, and publishes what happens as typed events
(`sketchpilot.events`) on its `EventBus`. The web page (`web/`), the headless runner
(`control/headless.py`), the studies and a fleet node are adapters over it: they call
its methods for what users ask, and subscribe to its bus for what it decides.

```
 frames ──> Flight.on_frame ──(new decision)──┐
 loop (100 Hz grid) ───────────────────────────┼──> tick ──> Decision ──> drone.send
 stop / land / emergency ──────────────────────┘                 └──> bus
```

`tick` is the only place a command is merged and sent: on the loop's grid, after a
frame brought a new autopilot decision (so it flies without waiting for the grid), and
at once on stop, land and emergency (so the hover starts that very moment, before the
drone's own request is awaited).

Build it with `build_station(drone, clock, params, ...)`; everything it holds is passed
to constructors there, nothing is rewired afterwards. The core is pure enough to step on
a `FakeClock` with no sockets: call `tick`, `on_frame` and the buttons with the time.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from sketchpilot.clock import Clock, SimClock
from sketchpilot.control.arbiter import Arbiter, ArbiterParams
from sketchpilot.control.autopilot import OrbitPlan
from sketchpilot.control.flight import Flight
from sketchpilot.control.flight_params import FlightParams
from sketchpilot.control.loop import Assist, AssistExtras, ControlLoop
from sketchpilot.dataset.collector import DatasetCollector
from sketchpilot.drone.api import Drone, DroneState, Frame, Telemetry
from sketchpilot.errors import CollectionError, CommandRejected, LinkLost, SketchpilotError
from sketchpilot.events import (
    ActionCode,
    Decision,
    EventBus,
    ModeChanged,
    NoticeCode,
    UserAction,
)
from sketchpilot.geometry import BoxPx
from sketchpilot.vision.factory import NETWORK_KINDS, make_tracker
from sketchpilot.vision.tracker import Tracker, TrackResult

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class StationParams:
    """control_rate_hz: the loop's rate (the paper's 100 Hz; 1-1000).
    assisted: with tracking, orbit and collection (a `Flight`); False flies MANUAL only.
    arbiter, flight: their own tuning.

    Raises:
        ValueError: a rate out of range.
    """

    control_rate_hz: float = 100.0
    assisted: bool = True
    arbiter: ArbiterParams = field(default_factory=ArbiterParams)
    flight: FlightParams = field(default_factory=FlightParams)

    def __post_init__(self) -> None:
        rate = self.control_rate_hz
        if not (isinstance(rate, (int, float)) and math.isfinite(rate) and 1 <= rate <= 1000):
            raise ValueError(f"control_rate_hz must be 1-1000, got {rate!r}")


class Station:
    """The arbiter, the loop, the flight and the buttons of one drone (see the module).

    drone: the drone the loop sends to. flight: tracks the frames and decides for the
    autopilot; None flies MANUAL only. assist, extras: what the loop and the buttons
    use of it (default: the flight itself; tests pass small fakes). after_frame:
    called with each frame once it has been tracked and flown (the headless runner's
    trace). The simulator's ground truth, where there is one, travels on each frame
    (`Frame.truth`).
    """

    def __init__(
        self,
        drone: Drone,
        clock: Clock,
        arbiter: Arbiter,
        bus: EventBus,
        *,
        flight: Flight | None = None,
        assist: Assist | None = None,
        extras: AssistExtras | None = None,
        control_rate_hz: float = 100.0,
        after_frame: Callable[[Frame], None] | None = None,
    ) -> None:
        self.drone = drone
        self.clock = clock
        self.arbiter = arbiter
        self.bus = bus
        self.flight = flight
        self.assist: Assist | None = assist if assist is not None else flight
        self.extras: AssistExtras | None = extras if extras is not None else flight
        self.loop = ControlLoop(
            drone,
            arbiter,
            clock,
            rate_hz=control_rate_hz,
            assist=self.assist,
            on_decision=bus.publish,
        )
        self._after_frame = after_frame
        self._last_frame: Frame | None = None

    # --- the command -----------------------------------------------------------------

    def tick(self, now_s: float) -> Decision:
        """Merge and send the command for `now_s` (see the module docstring)."""
        self.loop.tick(now_s)
        return self.loop.last_decision

    @property
    def last_decision(self) -> Decision:
        return self.loop.last_decision

    @property
    def last_frame(self) -> Frame | None:
        """The newest frame the pump took (None before the first)."""
        return self._last_frame

    async def run(self) -> None:
        """The loop on its grid and the frame pump (cancel to stop)."""
        if self.flight is not None:
            self.bus.publish(ModeChanged(self.clock.now_s(), self.flight.mode))
        async with asyncio.TaskGroup() as group:
            group.create_task(self.loop.run(), name="control loop")
            group.create_task(self.track_frames(), name="frames")

    async def on_frame(
        self, frame: Frame, telemetry: Telemetry | None = None
    ) -> TrackResult | None:
        """Track `frame`; a new autopilot decision is flown at once."""
        result = None
        self._last_frame = frame
        flight = self.flight
        if flight is not None:
            before = flight.last_decision
            result = await flight.on_frame(frame, telemetry)
            if flight.last_decision is not before and flight.last_decision is not None:
                self.tick(self.clock.now_s())
        if self._after_frame is not None:
            self._after_frame(frame)
        return result

    async def track_frames(self) -> None:
        """Track every frame the drone sends until its link ends (cancel to stop)."""
        try:
            async for frame in self.drone.frames():
                try:
                    await self.on_frame(frame, self.drone.last_telemetry)
                except (ValueError, CommandRejected, CollectionError) as exc:
                    # The one place a frame's failure is caught: stop tracking (the
                    # autopilot's axes hover), say why, and go on with the next frame.
                    log.exception("frame %d failed", frame.frame_id)
                    if self.flight is not None:
                        self.flight.fail(NoticeCode.TRACKING_FAILED, f"Tracking stopped: {exc}")
        except LinkLost as exc:
            if self.flight is not None:
                self.flight.fail(NoticeCode.LINK_LOST, f"Link lost: {exc}")

    # --- the buttons -----------------------------------------------------------------

    def stop(self, who: str = "") -> None:
        """Hover now: every held stroke ends, the autonomous mode is left (go resumes it)."""
        now_s = self.clock.now_s()
        self._announce(now_s, ActionCode.STOP, who)
        self._hold(now_s)

    def go(self, who: str = "") -> None:
        """Resume the autopilot that a stop (or land, or emergency) suspended."""
        now_s = self.clock.now_s()
        self._announce(now_s, ActionCode.GO, who)
        self.arbiter.go()
        if self.assist is not None:
            self.assist.go(now_s)

    async def land(self, who: str = "", *, held: Callable[[], None] | None = None) -> None:
        """Hover now, then ask the drone to land. held: called once the hover is sent,
        before the drone is asked (a page shows its user the stop at once).

        Raises:
            SketchpilotError: the drone refused or did not answer.
        """
        self._hold(self.clock.now_s(), held)
        await self.drone.land()
        self._announce(self.clock.now_s(), ActionCode.LAND, who)

    async def emergency(self, who: str = "", *, held: Callable[[], None] | None = None) -> None:
        """Hover now, then cut the motors. held: as for `land`.

        Raises:
            SketchpilotError: the drone refused or did not answer.
        """
        self._hold(self.clock.now_s(), held)
        await self.drone.emergency()
        self._announce(self.clock.now_s(), ActionCode.EMERGENCY, who)

    async def takeoff(self, who: str = "") -> None:
        """Take off. A new flight ends a stop as go does: a target selected on the ground
        (or before the landing) is tracked from now on.

        Raises:
            SketchpilotError: the drone refused (not landed) or did not answer.
        """
        await self.drone.takeoff()
        now_s = self.clock.now_s()
        self._announce(now_s, ActionCode.TAKEOFF, who)
        self.arbiter.go()
        if self.assist is not None:
            self.assist.go(now_s)

    async def reset(self, who: str = "") -> None:
        """Put a crashed drone back, ready to fly (refused while it flies: a reset in the
        air would put the simulator's drone back on its pad, and land a real one).

        Raises:
            CommandRejected: the telemetry says the drone is in the air.
            SketchpilotError: the drone refused or did not answer.
        """
        telemetry = self.drone.last_telemetry
        state = None if telemetry is None else telemetry.state
        if state is not None and (state.airborne or state is DroneState.LANDING):
            if state is DroneState.LANDING:
                now = "is landing: wait until it has landed"
            else:
                now = "is flying: press Land first"
            raise CommandRejected(
                "reset is for a drone that crashed or was stopped with Emergency, and this "
                f"one {now}"
            )
        await self.drone.reset()
        self._announce(self.clock.now_s(), ActionCode.RESET, who)

    def select_target(self, box_px: BoxPx, image_size_px: tuple[int, int], who: str = "") -> None:
        """Track the object in `box_px` (of a `image_size_px` image). A selection never
        ends a stop, whoever makes it: while stopped the flight remembers the target and
        waits for go. (`control/selection.py` says which boxes a user may draw.)

        Raises:
            CommandRejected: the flight refused the box (nothing changes).
        """
        now_s = self.clock.now_s()
        if self.assist is not None:
            self.assist.select_target(box_px, image_size_px, now_s)
        corners = f"[{box_px.x:.0f}, {box_px.y:.0f}, {box_px.w:.0f}, {box_px.h:.0f}] px"
        self.bus.publish(
            UserAction(now_s, ActionCode.SELECT, f"{who or 'someone'} selected {corners}")
        )

    def start_orbit(self, plan: OrbitPlan) -> None:
        """Circle the tracked target.

        Raises:
            CommandRejected: stopped (go first), on the ground (take off first), no target
                is tracked, or there is no flight.
        """
        extras = self._require_extras("orbiting")
        telemetry = self.drone.last_telemetry
        # The ground first: a landing latches the stop, and Go flies nothing there.
        if telemetry is not None and not telemetry.state.airborne:
            raise CommandRejected("the drone is on the ground: take off, then start the orbit")
        if self.arbiter.stopped:
            raise CommandRejected("the drone is stopped: press Go, then start the orbit")
        extras.start_orbit(plan, self.clock.now_s())

    def stop_orbit(self) -> None:
        self._require_extras("orbiting").stop_orbit(self.clock.now_s())

    def start_collection(self, name: str, label: str) -> None:
        """Raises: CollectionError, ValueError (see `Flight.start_collection`);
        CommandRejected: there is no flight."""
        self._require_extras("dataset collection").start_collection(name, label)

    def stop_collection(self) -> None:
        self._require_extras("dataset collection").stop_collection()

    def pilot_changed(self, name: str) -> None:
        """Who pilots changed (the page knows the names): for the flight log."""
        self.bus.publish(UserAction(self.clock.now_s(), ActionCode.PILOT, name))

    async def land_if_flying(self) -> None:
        """On the way out: ask a flying drone to land (never raises)."""
        telemetry = self.drone.last_telemetry
        if telemetry is not None and telemetry.state.airborne:
            with contextlib.suppress(SketchpilotError):
                await self.drone.land()

    async def aclose(self) -> None:
        """Let the flight finish the image it is writing and stop collecting (never raises)."""
        if self.flight is not None:
            with contextlib.suppress(SketchpilotError):
                await self.flight.aclose()

    # --- inside ----------------------------------------------------------------------

    def _hold(self, now_s: float, held: Callable[[], None] | None = None) -> None:
        self.arbiter.stop()
        if self.assist is not None:
            self.assist.stop(now_s)
        # Hover from this very moment, without waiting for the next tick.
        self.tick(now_s)
        if held is not None:
            held()

    def _announce(self, now_s: float, code: ActionCode, who: str) -> None:
        self.bus.publish(UserAction(now_s, code, f"{who or 'someone'} pressed {code.value}"))

    def _require_extras(self, what: str) -> AssistExtras:
        if self.extras is None:
            raise CommandRejected(f"{what} is not available on this server (no tracking)")
        return self.extras


def tracks_in_thread(tracker: str, clock: Clock) -> bool:
    """Whether a station flying this tracker kind should track in a worker thread: the
    learned tracker's network takes a few milliseconds a frame, off the event loop that
    also runs the 100 Hz control loop; never on simulated time, where a frame must be
    tracked before time moves on."""
    return tracker in NETWORK_KINDS and not isinstance(clock, SimClock)


def build_station(
    drone: Drone,
    clock: Clock,
    params: StationParams | None = None,
    *,
    bus: EventBus | None = None,
    tracker_factory: Callable[[], Tracker] | None = None,
    collector: DatasetCollector | None = None,
    after_frame: Callable[[Frame], None] | None = None,
    tracker_seed: int | None = None,
    tracker: str = "default",
) -> Station:
    """The station for `drone`, built in one place.

    bus: the bus to publish on (a new one by default; subscribe before flying).
    tracker_factory: a fresh tracker per selection (default: `make_tracker(tracker)`,
    seeded with `tracker_seed`, None for fresh random numbers). collector: keeps the
    dataset (None: no collection).
    """
    params = params or StationParams()
    bus = bus or EventBus()
    flight = None
    if isinstance(clock, SimClock) and params.flight.save_in_thread:
        # Simulated time runs on while a thread writes: write in the call, so that a
        # run's photos repeat whatever the machine's load.
        flight_params = dataclasses.replace(params.flight, save_in_thread=False)
        params = dataclasses.replace(params, flight=flight_params)
    if params.assisted:
        if tracker_factory is None:
            rng = np.random.default_rng(tracker_seed)

            def default_tracker() -> Tracker:
                return make_tracker(tracker, rng)

            tracker_factory = default_tracker
        flight = Flight(
            tracker_factory,
            clock,
            params.flight,
            collector=collector,
            publish=bus.publish,
            camera=drone.camera,
        )
    return Station(
        drone,
        clock,
        Arbiter(params.arbiter),
        bus,
        flight=flight,
        control_rate_hz=params.control_rate_hz,
        after_frame=after_frame,
    )
