"""`Flight`: semi-autonomous flight, composed for the control loop and the web server.

It joins the tracker, the mode state machine, the autopilot and the dataset collector
(and, when given, a flight log), and implements the loop's `Assist` seam
(`sketchpilot.control.loop`): the loop asks it for `autopilot_command(now_s)` and
`pilot_axes()` every tick, the web server passes the user's selections and buttons and
reads `status()`.

Frames come in through `on_frame` (the station's frame pump calls it): each one is
tracked, the autopilot decides the command for it, the mode machine sees whether the
target is still held, and the collector may keep the frame. `on_frame` says whether it
made a new decision, so the station flies it at once instead of at the next tick.
Tracking results (`Tracked`) and notices (`FlightNotice`) go to `publish`.

Safety: a decision older than `command_timeout_s` (frames stopped coming) flies hover on
the autopilot's axes; LOST hovers and falls back to MANUAL after `lost_timeout_s`; stop
leaves any autonomous mode at once and only `go` resumes it; nothing is flown on the
ground; the guard backs off for a limited time (`holds.py`). The autopilot never
descends below its `min_altitude_m`.
"""

from __future__ import annotations

import asyncio
import logging
import math
from collections.abc import Callable
from dataclasses import dataclass, field

from sketchpilot.clock import Clock
from sketchpilot.command import Axis, PartialCommand
from sketchpilot.control.advice import MODE_TEXT, flight_warnings
from sketchpilot.control.autopilot import Autopilot, AutopilotOutput, AutopilotParams, OrbitPlan
from sketchpilot.control.holds import Holds
from sketchpilot.control.keeper import PhotoKeeper
from sketchpilot.control.loop import AssistStatus, CollectionStatus, TrackStatus
from sketchpilot.control.modes import Mode, ModeEvent, ModeState
from sketchpilot.control.orbit_watch import OrbitWatch
from sketchpilot.control.selection import check_on_frame, matching_object
from sketchpilot.dataset.collector import DatasetCollector
from sketchpilot.dataset.sample import DatasetSample
from sketchpilot.drone.api import CameraInfo, Frame, Telemetry
from sketchpilot.errors import CommandRejected, SketchpilotError
from sketchpilot.events import Event, FlightNotice, ModeChanged, NoticeCode, Tracked
from sketchpilot.geometry import BoxPx
from sketchpilot.sim.truth import GroundTruth
from sketchpilot.vision.tracker import Tracker, TrackResult

log = logging.getLogger(__name__)

_HOVER = PartialCommand(0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True, slots=True)
class FlightParams:
    """lost_timeout_s: how long LOST searches before falling back to MANUAL (> 0).
    command_timeout_s: an autopilot decision older than this flies hover (> 0).
    min_target_px: the smallest selection side accepted, in pixels (>= 1).
    notice_s: how long a one-off notice (orbit done, target given up) stays shown.
    max_backoff_s: the distance guard backs off for at most this long at a time (> 0).
    track_in_thread: run the tracker in a worker thread, so that the 100 Hz loop and
    the server keep their timing while a frame is tracked (numpy and OpenCV release the
    GIL), at the price of a thread hop in each frame's latency (`bench/autopilot.py`
    measures both). Never on simulated time, where a frame must be tracked before time
    moves on.
    autopilot: the autopilot's tuning.

    Raises:
        ValueError: a value out of its range.
    """

    lost_timeout_s: float = 3.0
    command_timeout_s: float = 0.5
    min_target_px: float = 8.0
    notice_s: float = 5.0
    max_backoff_s: float = 2.0
    track_in_thread: bool = False
    autopilot: AutopilotParams = field(default_factory=AutopilotParams)

    def __post_init__(self) -> None:
        for name in ("lost_timeout_s", "command_timeout_s", "notice_s", "max_backoff_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a positive number of seconds, got {value!r}")
        if not (math.isfinite(self.min_target_px) and self.min_target_px >= 1):
            raise ValueError(f"min_target_px must be >= 1, got {self.min_target_px!r}")


class Flight:
    """Tracker + modes + autopilot + collector for one drone (see the module docstring).

    tracker_factory: builds a fresh tracker for each selection.
    clock: the flight's clock (the same one the control loop runs on).
    collector: keeps the dataset while TRACKING or ORBIT; None: no collection.
    publish: called with each `Tracked` result and `FlightNotice` (mode changes,
        warnings): the station's bus, which the page and the flight log hear.
    camera: the flown drone's camera, saved with each collection (None: not known).
    """

    def __init__(
        self,
        tracker_factory: Callable[[], Tracker],
        clock: Clock,
        params: FlightParams | None = None,
        *,
        collector: DatasetCollector | None = None,
        publish: Callable[[Event], None] | None = None,
        camera: CameraInfo | None = None,
    ) -> None:
        self._params = params if params is not None else FlightParams()
        self._tracker_factory = tracker_factory
        self._clock = clock
        self._publish = publish
        self._keeper = PhotoKeeper(
            collector, camera, on_saved=self._photo_kept, on_failed=self._collection_failed
        )
        self._autopilot = Autopilot(self._params.autopilot)
        self._state = ModeState()
        self._tracker: Tracker | None = None
        self._frame: Frame | None = None
        self._truth: GroundTruth | None = None
        self._result: TrackResult | None = None
        self._result_frame_id = -1
        self._decision: AutopilotOutput | None = None
        self._decision_s = -math.inf
        self._lost_since_s: float | None = None
        self._target_name: str | None = None
        self._notice: tuple[str, float] | None = None
        self._holds = Holds(self._params.max_backoff_s)
        self._telemetry: Telemetry | None = None
        self._watch = OrbitWatch()
        self.events: list[FlightNotice] = []

    # --- what the loop and the server read ------------------------------------------

    @property
    def mode(self) -> Mode:
        return self._state.mode

    @property
    def mode_state(self) -> ModeState:
        return self._state

    @property
    def autopilot(self) -> Autopilot:
        return self._autopilot

    @property
    def last_decision(self) -> AutopilotOutput | None:
        """The autopilot's newest decision (None before the first tracked frame)."""
        return self._decision

    @property
    def target_name(self) -> str | None:
        """The simulator object the selection matched (None on a real drone)."""
        return self._target_name

    def autopilot_command(self, now_s: float) -> PartialCommand | None:
        """The autopilot's axes for this tick; None in MANUAL."""
        self._check_lost_timeout(now_s)
        mode = self._state.mode
        if mode is Mode.MANUAL:
            return None
        if mode is Mode.LOST:
            # During an orbit the search flies; otherwise hover.
            return self._watch.command(self._telemetry) or _HOVER
        decision = self._decision
        if decision is None or now_s - self._decision_s > self._params.command_timeout_s:
            # No fresh frame (or on the ground): the command expires and the drone hovers.
            return _HOVER
        return self._holds.held(decision.command, now_s)

    @property
    def steering(self) -> bool:
        """The autopilot flies (TRACKING, ORBIT); in LOST its axes only hover."""
        return self._state.mode in (Mode.TRACKING, Mode.ORBIT)

    def pilot_axes(self) -> frozenset[Axis]:
        """The axes left to the pilot; the distance guard takes pitch while too close."""
        axes = self._state.mode.pilot_axes
        if self._state.mode is Mode.TRACKING and self._too_close():
            return axes - {Axis.PITCH}
        return axes

    def status(self) -> AssistStatus:
        track = None
        if self._result is not None and self._tracker is not None:
            r = self._result
            track = TrackStatus(self._result_frame_id, r.box_px, r.psr, r.ok)
        return AssistStatus(
            mode=self._state.mode.name,
            track=track,
            warnings=self._warnings(),
            collection=self._collection_status(),
            orbit=self._autopilot.orbit_status(self._watch.search_left_s(self._clock.now_s())),
        )

    # --- what the users ask for ------------------------------------------------------

    def select_target(self, box_px: BoxPx, image_size_px: tuple[int, int], now_s: float) -> None:
        """Start tracking the object in `box_px` of the newest frame, and enter TRACKING.

        image_size_px: (width, height) of the image the box was drawn on.

        Raises:
            CommandRejected: no frame yet, a box outside the image or too small, or an
                image size that is not the camera's.
        """
        frame = self._frame
        if frame is None:
            raise CommandRejected("no camera image yet: wait for the video, then select")
        check_on_frame(
            box_px, image_size_px, (frame.width_px, frame.height_px), self._params.min_target_px
        )
        tracker = self._tracker_factory()
        try:
            result = tracker.init(frame.image, box_px)
        except ValueError as exc:
            raise CommandRejected(f"cannot track that selection: {exc}") from None
        self._tracker = tracker
        self._result, self._result_frame_id = result, frame.frame_id
        self._autopilot.select(box_px)
        self._decision, self._decision_s = None, -math.inf
        self._holds.backing_off_since_s = None
        self._target_name = matching_object(self._truth, frame.frame_id, box_px)
        self._lost_since_s = None
        if self._holds.stopped:
            # Stop wins: remember the target, track it for the overlay, fly on it at go.
            self._autopilot.stop_orbit()
            self._state = ModeState(Mode.MANUAL, Mode.TRACKING)  # the warnings say "Go"
            return
        self._transition(ModeEvent.SELECT, now_s)

    def stop(self, now_s: float) -> None:
        """Leave any autonomous mode at once (hover); only `go` resumes it."""
        self._holds.stopped = True
        self._transition(ModeEvent.STOP, now_s)

    def go(self, now_s: float) -> None:
        """Resume the mode that stop left (nothing to resume: nothing happens)."""
        self._holds.stopped = False
        self._decision, self._decision_s = None, -math.inf
        self._transition(ModeEvent.GO, now_s)
        if self._state.mode is Mode.LOST and self._lost_since_s is None:
            self._lost_since_s = now_s
        if self._state.mode is Mode.ORBIT:
            self._autopilot.resume_orbit()

    def start_orbit(self, plan: OrbitPlan, now_s: float) -> None:
        """Frame the tracked target, then circle it (`sketchpilot.control.orbit`).

        Raises:
            ModeRefused: no target is tracked (not in TRACKING or ORBIT).
            CommandRejected: the plan's radius is over the orbit's radius limit.
        """
        frame = self._frame
        if (
            self._state.mode not in (Mode.TRACKING, Mode.ORBIT)
            or self._result is None
            or frame is None
        ):
            self._transition(ModeEvent.ORBIT, now_s)  # raises ModeRefused with the reason
            return
        self._autopilot.start_orbit(plan, self._result.box_px, frame.height_px)
        self._watch.search = None
        self._transition(ModeEvent.ORBIT, now_s)
        status = self._autopilot.orbit_status()
        if plan.frame and status is not None:
            self._emit(
                now_s,
                NoticeCode.ORBIT_FRAMING,
                f"Framing the target first (its box {status.framing_frac:.0%} of the image "
                f"height, within {status.max_radius_m:g} m), then circling it.",
            )

    def stop_orbit(self, now_s: float) -> None:
        """End an orbit and keep tracking the target (after a stop: go resumes TRACKING).
        A search for a target lost during the orbit ends too: the drone hovers."""
        self._autopilot.stop_orbit()
        self._watch.search = None
        if self._state.mode is Mode.ORBIT:
            self._transition(ModeEvent.ORBIT_DONE, now_s)
        elif self._state.resume is Mode.ORBIT:
            self._state = ModeState(self._state.mode, Mode.TRACKING)

    def release(self, now_s: float) -> None:
        """Forget the target (deselect, land, emergency): back to MANUAL."""
        self._tracker = None
        self._result = None
        self._autopilot.stop_orbit()
        self._watch.search = None
        self._transition(ModeEvent.RELEASE, now_s)

    def start_collection(self, name: str, label: str) -> None:
        """Collect images of the target as collection `name`, labelled `label`.

        Raises:
            CollectionError: no collector was configured, or the collector refused.
            ValueError: a bad name or label.
        """
        self._keeper.start(name, label)
        self._watch.reset_coverage()

    def stop_collection(self) -> None:
        """Stop collecting; writes the COCO annotations (safe when not collecting)."""
        self._keeper.stop()

    # --- frames ----------------------------------------------------------------------

    def fail(self, code: NoticeCode, text: str) -> None:
        """A frame could not be handled, or the link is gone: forget the target (the
        autopilot's axes hover) and tell the users why."""
        now_s = self._clock.now_s()
        self.release(now_s)
        self._emit(now_s, code, text)

    async def on_frame(
        self,
        frame: Frame,
        truth: GroundTruth | None = None,
        telemetry: Telemetry | None = None,
    ) -> TrackResult | None:
        """Track one frame, decide its command, and maybe keep it for the dataset.

        Returns the tracker's result, or None when no target is selected. The image is
        written in a worker thread; this call never waits for the disk.
        """
        self._frame = frame
        if telemetry is not None:
            self._telemetry = telemetry
        if truth is not None and truth.frame_id == frame.frame_id:
            self._truth = truth
        if telemetry is not None:
            self._holds.airborne = telemetry.state.airborne
        tracker = self._tracker
        if tracker is None:
            return None
        try:
            if self._params.track_in_thread:
                result = await asyncio.to_thread(tracker.update, frame.image)
            else:
                result = tracker.update(frame.image)
        except (ValueError, SketchpilotError) as exc:
            # For example a camera that changed its image size: the target is gone.
            log.warning("tracking failed: %s", exc)
            now_s = self._clock.now_s()
            self.release(now_s)
            self._emit(now_s, NoticeCode.TRACKING_FAILED, f"Tracking stopped: {exc}")
            return None
        if tracker is not self._tracker:
            return None  # a new selection (or a release) came in meanwhile
        self._result, self._result_frame_id = result, frame.frame_id
        now_s = self._clock.now_s()
        mode = self._state.mode
        found = self._watch.seen(result.ok)
        if found and mode is Mode.LOST:
            self._lost_since_s = None
            self._transition(ModeEvent.REACQUIRED, now_s)
            resumed = self._watch.found(self._autopilot)
            if resumed is not None:
                self._emit(now_s, NoticeCode.ORBIT_RESUMED, resumed)
        elif not result.ok and mode in (Mode.TRACKING, Mode.ORBIT):
            self._lost_since_s = now_s
            last = None if self._decision is None else self._decision.command
            searching = (
                self._watch.lost(self._autopilot, now_s, last) if mode is Mode.ORBIT else None
            )
            self._decision = None
            self._transition(ModeEvent.TARGET_LOST, now_s)
            if searching is not None:
                self._emit(now_s, NoticeCode.ORBIT_SEARCH, searching)
        self._check_lost_timeout(now_s)
        if self._publish is not None:
            self._publish(Tracked(frame, result, self._state.mode))
        if self._holds.grounded:
            self._decision = None  # nothing is flown on the ground, not even the last one
        elif self._state.mode in (Mode.TRACKING, Mode.ORBIT) and result.ok:
            self._decide(frame, result, telemetry, now_s)
        if self._state.mode.collecting:
            truth = self._truth if self._truth and self._truth.frame_id == frame.frame_id else None
            self._keeper.offer(frame, result, telemetry, truth, self._target_name)
        return result

    async def flush(self) -> None:
        """Wait until the image being written (if any) is in place."""
        await self._keeper.flush()

    async def aclose(self) -> None:
        """Wait for an image still being written, then stop collecting."""
        await self.flush()
        self.stop_collection()

    # --- inside ----------------------------------------------------------------------

    def _decide(
        self, frame: Frame, result: TrackResult, telemetry: Telemetry | None, now_s: float
    ) -> None:
        was_close = self._too_close()
        decision = self._autopilot.update(
            result, telemetry, frame.width_px, frame.height_px, frame.time_s
        )
        self._decision, self._decision_s = decision, now_s
        self._holds.on_decision(decision.too_close, now_s)
        if decision.too_close and not was_close and decision.warning is not None:
            self._emit(now_s, NoticeCode.TOO_CLOSE, decision.warning)
        if decision.orbit_framed:
            self._emit(now_s, NoticeCode.ORBIT_CIRCLING, self._watch.framed_text(self._autopilot))
        if decision.orbit_failed is not None:
            self._autopilot.stop_orbit()
            self._transition(ModeEvent.ORBIT_DONE, now_s)
            text = f"Orbit cancelled: {decision.orbit_failed}. Tracking the target."
            self._notice = (text, now_s + 3 * self._params.notice_s)
            self._emit(now_s, NoticeCode.ORBIT_FAILED, text)
        if decision.orbit_done and self._watch.may_end(self._autopilot, self._keeper.active):
            self._autopilot.stop_orbit()
            self._transition(ModeEvent.ORBIT_DONE, now_s)
            collecting = self._keeper.active
            text = self._watch.done_text(decision.orbit_turned_deg, collecting)
            self._notice = (text, now_s + self._params.notice_s)
            self._emit(now_s, NoticeCode.ORBIT_DONE, text)

    def _too_close(self) -> bool:
        return self._decision is not None and self._decision.too_close

    def _check_lost_timeout(self, now_s: float) -> None:
        since = self._lost_since_s
        if self._state.mode is not Mode.LOST or since is None:
            return
        search = self._watch.search
        timeout_s = self._params.lost_timeout_s if search is None else search.total_s
        if now_s - since >= timeout_s:
            self._lost_since_s = None
            self._tracker, self._result = None, None
            status = self._autopilot.orbit_status()
            self._autopilot.stop_orbit()
            self._transition(ModeEvent.LOST_TIMEOUT, now_s)
            text = "Target not found again: back to manual flight. Select it again to track."
            if search is not None and status is not None:
                text = self._watch.gave_up(status.turned_deg, search.total_s)
                self._emit(now_s, NoticeCode.ORBIT_GAVE_UP, text)
            # Long enough to read what to try.
            self._notice = (text, now_s + 3 * self._params.notice_s)

    def _transition(self, event: ModeEvent, now_s: float) -> None:
        before = self._state
        self._state = before.on(event)
        mode = self._state.mode
        if mode is Mode.TRACKING and self._autopilot.orbit is not None:
            self._autopilot.stop_orbit()
        if mode is not before.mode:
            if self._publish is not None:
                self._publish(ModeChanged(now_s, mode))
            self._emit(now_s, NoticeCode.MODE, MODE_TEXT[mode])

    def _emit(self, now_s: float, code: NoticeCode, text: str) -> None:
        event = FlightNotice(now_s, code, text)
        self.events.append(event)
        del self.events[:-100]
        log.info("%s: %s", code.value, text)
        if self._publish is not None:
            self._publish(event)

    def _warnings(self) -> tuple[str, ...]:
        now_s, mode = self._clock.now_s(), self._state.mode
        search = self._watch.search
        decision = self._decision
        warnings = flight_warnings(
            mode,
            lost_timeout_s=self._params.lost_timeout_s,
            search_left_s=None if search is None else search.left_s(now_s),
            autopilot_warning=None if decision is None else decision.warning,
            holds=self._holds.warnings(mode.autonomous, self._state.resume is not None, now_s),
            collection_failure=self._keeper.failure,
            collecting=self._keeper.active,
        )
        if self._notice is not None:
            text, until_s = self._notice
            if self._clock.now_s() < until_s:
                warnings.append(text)
            else:
                self._notice = None
        return tuple(warnings)

    def _collection_status(self) -> CollectionStatus | None:
        return self._keeper.status(self._watch.coverage.coverage)

    def _photo_kept(self, sample: DatasetSample) -> None:
        all_round = self._watch.photo_kept(sample.view_azimuth_rad)
        if all_round is not None:
            self._emit(self._clock.now_s(), NoticeCode.ALL_ROUND, all_round)

    def _collection_failed(self, reason: str) -> None:
        self._emit(
            self._clock.now_s(), NoticeCode.COLLECTION_FAILED, f"Collection stopped: {reason}"
        )
