"""A headless flight on the stepped simulator, faster than real time.

`SimFlight` builds the same `Station` that `sketchpilot serve` puts behind the web page
(simulated drone, arbiter, 100 Hz control loop, `Flight` with its tracker and
collector), with a script instead of the page, on a `SimClock`: simulated time moves
as fast as the CPU allows, so a minute of flight takes seconds. `sketchpilot collect`
and the closed-loop checks use it as a script would: take off, select an object by its
name (from the simulator's ground truth), hold strokes as a pilot would, orbit, land.

Every tracked frame is logged to `trace` (ground truth and what the flight did), and
crashes are counted from the telemetry.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

import numpy as np
import numpy.typing as npt

from sketchpilot.clock import SimClock
from sketchpilot.command import Command
from sketchpilot.control.flight import Flight
from sketchpilot.control.flight_params import FlightParams
from sketchpilot.control.modes import Mode
from sketchpilot.control.station import StationParams, build_station
from sketchpilot.dataset.collector import CollectorParams, DatasetCollector
from sketchpilot.drone.api import DroneState, Frame
from sketchpilot.drone.sim import SimDrone
from sketchpilot.errors import CommandRejected, SketchpilotError
from sketchpilot.events import EventBus
from sketchpilot.geometry import BoxPx
from sketchpilot.log.live import FlightLogger
from sketchpilot.sim.config import SimConfig
from sketchpilot.sim.truth import GroundTruth, ObjectTruth
from sketchpilot.sketch import Pad
from sketchpilot.vision.factory import make_tracker, tracker_name
from sketchpilot.vision.tracker import Tracker, TrackResult

PILOT_ID = "script"
TRUTH_TRACKER = "truth"
# Held strokes are refreshed this often: well inside the arbiter's dead-man time.
_REFRESH_S = 0.1


@dataclass(frozen=True, slots=True)
class TracePoint:
    """One tracked frame: what the world was and what the flight made of it."""

    time_s: float
    frame_id: int
    mode: Mode
    x_m: float
    y_m: float
    z_m: float
    yaw_rad: float
    target_box_px: BoxPx | None
    target_distance_m: float | None
    target_bearing_rad: float | None
    track_box_px: BoxPx | None
    track_ok: bool
    too_close: bool
    command: tuple[float, float, float, float]


class GroundTruthTracker:
    """A "tracker" that reads the target's box from the simulator's ground truth.

    For checking the flight itself apart from tracking errors: it is always on target
    while the object is in view (PSR `psr`), and lost when it is not. It follows the
    object whose ground-truth box best overlaps the box it was given.
    """

    def __init__(self, drone: SimDrone, psr: float = 30.0) -> None:
        self._drone = drone
        self._psr = psr
        self._name: str | None = None
        self._box = BoxPx(0, 0, 1, 1)

    def init(self, image: npt.NDArray[np.uint8], box_px: BoxPx) -> TrackResult:
        truth = self._drone.last_truth
        candidates = [] if truth is None else [o for o in truth.objects if o.box_px is not None]
        if not candidates:
            raise ValueError("no simulator object is in view")
        best = max(candidates, key=lambda o: o.box_px.iou(box_px) if o.box_px else 0.0)
        if best.box_px is None or best.box_px.iou(box_px) < 0.1:
            raise ValueError("no simulator object lies under the selection")
        self._name, self._box = best.name, box_px
        return TrackResult(box_px, self._psr, True, (box_px.cx, box_px.cy))

    def update(self, image: npt.NDArray[np.uint8]) -> TrackResult:
        truth = self._drone.last_truth
        obj = None if truth is None or self._name is None else truth.object(self._name)
        if obj is None or obj.box_px is None or not obj.visible:
            return TrackResult(self._box, 0.0, False, (self._box.cx, self._box.cy))
        self._box = obj.box_px
        return TrackResult(obj.box_px, self._psr, True, (obj.box_px.cx, obj.box_px.cy))


class SimFlight:
    """The stepped simulator with the whole control stack (see the module docstring).

    Use it as an async context manager. tracker: a `sketchpilot.vision.factory` kind, or "truth" for
    `GroundTruthTracker`. seed: the tracker's random numbers. data_dir: where
    collections go (None: no collector).
    """

    def __init__(
        self,
        config: SimConfig | None = None,
        *,
        tracker: str = "default",
        seed: int = 0,
        flight_params: FlightParams | None = None,
        data_dir: Path | None = None,
        collector_params: CollectorParams | None = None,
    ) -> None:
        if tracker != TRUTH_TRACKER:
            make_tracker(tracker, np.random.default_rng(seed))  # fail early on a bad name
        self.clock = SimClock()
        self.drone = SimDrone(config, clock=self.clock, paced=False)
        self.clock.set_advance(self.drone.advance_to)
        self.data_dir = data_dir
        rng = np.random.default_rng(seed)
        bus = EventBus()
        # With a data folder, the flight is logged (DATA/logs/) and collects there.
        self.flight_logger: FlightLogger | None = None
        collector: DatasetCollector | None = None
        if data_dir is not None:
            self.flight_logger = FlightLogger(
                data_dir,
                self.clock,
                name="collect",
                metadata={"drone": "sim", "tracker": tracker_name(tracker)},
            )
            bus.subscribe(self.flight_logger.on_event)
            collector = self.flight_logger.collector(collector_params)

        def new_tracker() -> Tracker:
            if tracker == TRUTH_TRACKER:
                return GroundTruthTracker(self.drone)
            return make_tracker(tracker, rng)

        # On simulated time a frame is tracked before time moves on (repeatable runs).
        params = dataclasses.replace(flight_params or FlightParams(), track_in_thread=False)
        self.station = build_station(
            self.drone,
            self.clock,
            StationParams(flight=params),
            bus=bus,
            tracker_factory=new_tracker,
            collector=collector,
            after_frame=self._record,
        )
        flight = self.station.flight
        assert flight is not None  # assisted
        self.flight: Flight = flight
        self.arbiter = self.station.arbiter
        self.loop = self.station.loop
        self.trace: list[TracePoint] = []
        self.crashes = 0
        self._tasks: list[asyncio.Task[None]] = []
        self._held: dict[Pad, Command] = {}

    async def __aenter__(self) -> SimFlight:
        await self.drone.connect()
        self._tasks = [
            asyncio.create_task(self.clock.run()),
            asyncio.create_task(self.station.run()),
            asyncio.create_task(self._watch_crashes()),
            asyncio.create_task(self._refresh_strokes()),
        ]
        if self.flight_logger is not None:
            self._tasks.append(asyncio.create_task(self.flight_logger.run(self.drone)))
        return self

    async def __aexit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        with contextlib.suppress(Exception):
            await self.flight.aclose()
        for task in reversed(self._tasks):
            task.cancel()
        for task in self._tasks:
            with contextlib.suppress(asyncio.CancelledError, SketchpilotError):
                await task
        if self.flight_logger is not None:
            self.flight_logger.close()
        await self.drone.close()

    # --- time ----------------------------------------------------------------------

    def now_s(self) -> float:
        return self.clock.now_s()

    async def wait(self, duration_s: float) -> None:
        """Let `duration_s` of simulated time pass."""
        await self.clock.sleep(duration_s)
        self._check_tasks()

    async def wait_for_state(self, states: tuple[DroneState, ...], timeout_s: float) -> None:
        """Wait until the drone's state is one of `states`.

        Raises:
            CommandRejected: not reached within timeout_s of simulated time.
        """
        deadline_s = self.now_s() + timeout_s
        while self.now_s() < deadline_s:
            telemetry = self.drone.last_telemetry
            if telemetry is not None and telemetry.state in states:
                return
            await self.wait(0.05)
        names = ", ".join(s.value for s in states)
        raise CommandRejected(f"the drone did not reach {names} within {timeout_s:g} s")

    # --- the pilot -----------------------------------------------------------------

    async def takeoff(self, timeout_s: float = 15.0) -> None:
        await self.station.takeoff(PILOT_ID)
        await self.wait_for_state((DroneState.HOVERING, DroneState.FLYING), timeout_s)

    async def land(self, timeout_s: float = 20.0) -> None:
        self.release_all()
        self.flight.release(self.now_s())
        await self.station.land(PILOT_ID)
        await self.wait_for_state(
            (DroneState.LANDED, DroneState.CRASHED, DroneState.EMERGENCY), timeout_s
        )

    def hold(self, pad: Pad, command: Command) -> None:
        """Hold a stroke on `pad` (its axes of `command`) until `release`."""
        self.arbiter.stroke(PILOT_ID, pad, command, self.now_s(), start=pad not in self._held)
        self._held[pad] = command

    def release(self, pad: Pad) -> bool:
        """Lift the stroke held on `pad`; False when none was held."""
        if self._held.pop(pad, None) is None:
            return False
        self.arbiter.end_stroke(PILOT_ID, pad, self.now_s())
        return True

    def release_all(self) -> None:
        for pad in list(self._held):
            self.release(pad)

    def stop(self) -> None:
        """The stop button: hover now and leave the autonomous mode."""
        self.release_all()
        self.station.stop(PILOT_ID)

    def go(self) -> None:
        self.station.go(PILOT_ID)

    # --- the target ----------------------------------------------------------------

    def truth(self) -> GroundTruth:
        truth = self.drone.last_truth
        if truth is None:
            raise CommandRejected("no simulator frame yet")
        return truth

    def object_truth(self, name: str) -> ObjectTruth:
        """The named object in the newest frame.

        Raises:
            ValueError: the world has no object of that name.
        """
        try:
            return self.truth().object(name)
        except KeyError as exc:
            raise ValueError(str(exc.args[0])) from None

    def select(self, name: str) -> BoxPx:
        """Select the named object from its ground-truth box in the newest frame.

        Raises:
            ValueError: no such object. CommandRejected: it is not in view, or the
                flight refused the box.
        """
        obj = self.object_truth(name)
        frame = self.drone.last_frame
        if frame is None or obj.box_px is None or not obj.visible:
            raise CommandRejected(f"the {name} is not in the camera's view")
        box = obj.box_px.clipped(frame.width_px, frame.height_px)
        if box is None:
            raise CommandRejected(f"the {name} is not in the camera's view")
        # A script selecting asks for tracking: it lifts a stop of its own (the page's
        # users press Go for that).
        self.arbiter.go()
        self.station.select_target(box, (frame.width_px, frame.height_px), PILOT_ID)
        return box

    # --- inside --------------------------------------------------------------------

    def _check_tasks(self) -> None:
        for task in self._tasks:
            if task.done() and not task.cancelled() and task.exception() is not None:
                raise SketchpilotError(f"the flight stopped: {task.exception()}")

    def _record(self, frame: Frame) -> None:
        truth = frame.truth
        if truth is None:
            return
        name = self.flight.target_name
        obj = None
        if name is not None:
            with contextlib.suppress(KeyError):
                obj = truth.object(name)
        status = self.flight.status().track
        decision = self.flight.last_decision
        pose = truth.pose
        self.trace.append(
            TracePoint(
                time_s=frame.time_s,
                frame_id=frame.frame_id,
                mode=self.flight.mode,
                x_m=pose.x_m,
                y_m=pose.y_m,
                z_m=pose.z_m,
                yaw_rad=pose.yaw_rad,
                target_box_px=None if obj is None or not obj.visible else obj.box_px,
                target_distance_m=None if obj is None else obj.distance_m,
                target_bearing_rad=None if obj is None else obj.bearing_rad,
                track_box_px=None if status is None else status.box_px,
                track_ok=status is not None and status.ok,
                too_close=decision is not None and decision.too_close,
                command=self.loop.last_command.as_tuple(),
            )
        )

    async def _watch_crashes(self) -> None:
        last = None
        async for telemetry in self.drone.telemetry():
            if telemetry.state is DroneState.CRASHED and last is not DroneState.CRASHED:
                self.crashes += 1
            last = telemetry.state

    async def _refresh_strokes(self) -> None:
        while True:
            await self.clock.sleep(_REFRESH_S)
            for pad, command in self._held.items():
                self.arbiter.stroke(PILOT_ID, pad, command, self.now_s(), start=False)
