"""`Flight`: semi-autonomous flight, composed for the control loop and the web server.

It joins the target's tracker (`tracking.py`: the tracker, the thread hop), the mode
machine (`flight_modes.py`), the autopilot and the dataset keeper (`keeper.py`), and
implements the loop's `Assist` seam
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

import contextlib
import dataclasses
import logging
import math
from collections.abc import Callable

from sketchpilot.clock import Clock
from sketchpilot.command import Axis, PartialCommand
from sketchpilot.control.advice import FlightNotices, flight_warnings
from sketchpilot.control.autopilot import Autopilot, AutopilotOutput, OrbitPlan
from sketchpilot.control.flight_modes import FlightModes
from sketchpilot.control.flight_params import FlightParams
from sketchpilot.control.holds import Holds
from sketchpilot.control.keeper import PhotoKeeper
from sketchpilot.control.loop import AssistStatus, CollectionStatus
from sketchpilot.control.modes import Mode, ModeEvent, ModeState
from sketchpilot.control.orbit_watch import OrbitWatch
from sketchpilot.control.selection import matching_object
from sketchpilot.control.tracking import TargetTracker
from sketchpilot.dataset.collector import DatasetCollector
from sketchpilot.dataset.sample import DatasetSample
from sketchpilot.drone.api import CameraInfo, Frame, Telemetry
from sketchpilot.errors import CommandRejected, SketchpilotError
from sketchpilot.events import Event, FlightNotice, NoticeCode, Tracked
from sketchpilot.geometry import BoxPx
from sketchpilot.vision.tracker import Tracker, TrackResult

log = logging.getLogger(__name__)

_HOVER = PartialCommand(0.0, 0.0, 0.0, 0.0)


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
        self._clock = clock
        self._publish = publish
        self._keeper = PhotoKeeper(
            collector,
            camera,
            on_saved=self._photo_kept,
            on_failed=self._collection_failed,
            in_thread=self._params.save_in_thread,
        )
        self._autopilot = Autopilot(self._params.autopilot)
        self._notices = FlightNotices(publish)
        self._target = TargetTracker(tracker_factory, in_thread=self._params.track_in_thread)
        self._decision: AutopilotOutput | None = None
        self._decision_s = -math.inf
        self._target_name: str | None = None
        self._holds = Holds(self._params.max_backoff_s)
        self._telemetry: Telemetry | None = None
        self._watch = OrbitWatch()
        self._modes = FlightModes(
            self._autopilot,
            self._watch,
            self._notices,
            publish,
            lost_timeout_s=self._params.lost_timeout_s,
            notice_s=self._params.notice_s,
        )

    # --- what the loop and the server read ------------------------------------------

    @property
    def mode(self) -> Mode:
        return self._modes.mode

    @property
    def mode_state(self) -> ModeState:
        return self._modes.state

    @property
    def events(self) -> list[FlightNotice]:
        """The newest notices, oldest first."""
        return self._notices.events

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
        mode = self._modes.mode
        if mode is Mode.MANUAL:
            return None
        if mode is Mode.LOST:  # during an orbit the search flies; otherwise hover
            return self._watch.command(self._telemetry) or _HOVER
        decision = self._decision
        if decision is None or now_s - self._decision_s > self._params.command_timeout_s:
            # No fresh frame (or on the ground): the command expires and the drone hovers.
            return _HOVER
        return self._holds.held(decision.command, now_s)

    @property
    def steering(self) -> bool:
        """The autopilot flies (TRACKING, ORBIT); in LOST its axes only hover."""
        return self._modes.mode in (Mode.TRACKING, Mode.ORBIT)

    def pilot_axes(self) -> frozenset[Axis]:
        """The axes left to the pilot; the distance guard takes pitch while too close."""
        axes = self._modes.mode.pilot_axes
        if self._modes.mode is Mode.TRACKING and self._too_close():
            return axes - {Axis.PITCH}
        return axes

    def status(self) -> AssistStatus:
        return AssistStatus(
            mode=self._modes.mode.name,
            track=self._target.status(),
            warnings=self._warnings(),
            collection=self._collection_status(),
            orbit=self._autopilot.orbit_status(self._watch.search_left_s(self._clock.now_s())),
            no_target=not self._target.tracking,
        )

    # --- what the users ask for ------------------------------------------------------

    def select_target(self, box_px: BoxPx, image_size_px: tuple[int, int], now_s: float) -> None:
        """Start tracking the object in `box_px` of the newest frame, and enter TRACKING.

        image_size_px: (width, height) of the image the box was drawn on.

        Raises:
            CommandRejected: no frame yet, a box outside the image or too small, or an
                image size that is not the camera's.
        """
        frame, _ = self._target.select(box_px, image_size_px, self._params.min_target_px)
        self._autopilot.select(box_px)
        self._decision, self._decision_s = None, -math.inf
        self._holds.backing_off_since_s = None
        self._target_name = matching_object(frame, box_px)
        self._modes.selected()
        if self._holds.stopped:
            # Stop wins: remember the target, track it for the overlay, fly on it at go.
            self._autopilot.stop_orbit()
            self._modes.state = ModeState(Mode.MANUAL, Mode.TRACKING)  # the warnings say "Go"
            return
        self._modes.on(ModeEvent.SELECT, now_s)

    def stop(self, now_s: float) -> None:
        """Leave any autonomous mode at once (hover); only `go` resumes it."""
        self._holds.stopped = True
        self._modes.on(ModeEvent.STOP, now_s)

    def go(self, now_s: float) -> None:
        """Resume the mode that stop left (nothing to resume: nothing happens)."""
        self._holds.stopped = False
        self._decision, self._decision_s = None, -math.inf
        self._modes.on(ModeEvent.GO, now_s)
        if self._modes.mode is Mode.LOST and self._modes.lost_since_s is None:
            self._modes.lost_since_s = now_s
        if self._modes.mode is Mode.ORBIT:
            self._autopilot.resume_orbit()

    def start_orbit(self, plan: OrbitPlan, now_s: float) -> None:
        """Frame the tracked target, then circle it (`sketchpilot.control.orbit`).

        Raises:
            ModeRefused: no target is tracked (not in TRACKING or ORBIT).
            CommandRejected: the plan's radius is over the orbit's radius limit.
        """
        frame, result = self._target.frame, self._target.result
        if self._modes.mode not in (Mode.TRACKING, Mode.ORBIT) or result is None or frame is None:
            self._modes.on(ModeEvent.ORBIT, now_s)  # raises ModeRefused with the reason
            return
        self._autopilot.start_orbit(plan, result.box_px, frame.height_px)
        self._watch.search = None
        self._modes.on(ModeEvent.ORBIT, now_s)
        status = self._autopilot.orbit_status()
        if plan.frame and status is not None:
            self._notices.emit(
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
        if self._modes.mode is Mode.ORBIT:
            self._modes.on(ModeEvent.ORBIT_DONE, now_s)
        elif self._modes.state.resume is Mode.ORBIT:
            self._modes.state = ModeState(self._modes.mode, Mode.TRACKING)

    def release(self, now_s: float) -> None:
        """Forget the target (deselect, land, emergency): back to MANUAL."""
        self._target.release()
        self._autopilot.stop_orbit()
        self._watch.search = None
        self._modes.on(ModeEvent.RELEASE, now_s)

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
        """Frames fail or the link is gone: forget the target (hover), tell the users why."""
        now_s = self._clock.now_s()
        self.release(now_s)
        self._notices.emit(now_s, code, text)

    async def on_frame(
        self, frame: Frame, telemetry: Telemetry | None = None
    ) -> TrackResult | None:
        """Track one frame, decide its command, and maybe keep it for the dataset.

        Returns the tracker's result, or None when no target is selected. A kept image
        is written in a worker thread, or in the call on simulated time (save_in_thread).
        """
        if telemetry is not None:
            self._telemetry = telemetry
            self._holds.airborne = telemetry.state.airborne
        try:
            result = await self._target.track(frame)
        except (ValueError, SketchpilotError) as exc:
            # For example a camera that changed its image size: the target is gone.
            log.warning("tracking failed: %s", exc)
            now_s = self._clock.now_s()
            self.release(now_s)
            self._notices.emit(now_s, NoticeCode.TRACKING_FAILED, f"Tracking stopped: {exc}")
            return None
        if result is None:
            return None  # no target, or a new selection (or a release) came in meanwhile
        box = result.box_px  # lost where the orbit knows the target is not (on what hid it)
        if result.on_target and not self._autopilot.plausible(box, telemetry, frame.width_px):
            result = dataclasses.replace(result, ok=False, held=False)
        now_s = self._clock.now_s()
        last = None if self._decision is None else self._decision.command
        if self._modes.on_result(result, now_s, last):
            self._decision = None
        self._reselect(frame)
        self._check_lost_timeout(now_s)
        if self._publish is not None:
            self._publish(Tracked(frame, result, self._modes.mode))
        if self._holds.grounded:
            self._decision = None  # nothing is flown on the ground, not even the last one
        elif self._modes.mode in (Mode.TRACKING, Mode.ORBIT) and result.on_target:
            self._decide(frame, result, telemetry, now_s)
        if self._modes.mode.collecting:
            self._keeper.offer(frame, result, telemetry, self._target_name)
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
            self._notices.emit(now_s, NoticeCode.TOO_CLOSE, decision.warning)
        if decision.orbit_framed:
            self._notices.emit(
                now_s, NoticeCode.ORBIT_CIRCLING, self._watch.framed_text(self._autopilot)
            )
        if decision.orbit_failed is not None:
            self._autopilot.stop_orbit()
            self._modes.on(ModeEvent.ORBIT_DONE, now_s)
            text = f"Orbit cancelled: {decision.orbit_failed}. Tracking the target."
            self._notices.show(text, now_s + 3 * self._params.notice_s)
            self._notices.emit(now_s, NoticeCode.ORBIT_FAILED, text)
        if decision.orbit_done and self._watch.may_end(self._autopilot, self._keeper.active):
            self._autopilot.stop_orbit()
            self._modes.on(ModeEvent.ORBIT_DONE, now_s)
            collecting = self._keeper.active
            text = self._watch.done_text(decision.orbit_turned_deg, collecting)
            self._notices.show(text, now_s + self._params.notice_s)
            self._notices.emit(now_s, NoticeCode.ORBIT_DONE, text)

    def _reselect(self, frame: Frame) -> None:
        """During an orbit's search, start the tracker afresh where the orbit says the
        target is, once (`OrbitWatch.reselect`); the search still wants it held 5 frames."""
        size = (frame.width_px, frame.height_px)
        box = self._watch.reselect(self._autopilot, self._telemetry, size)
        if box is not None:
            with contextlib.suppress(CommandRejected):
                self._target.select(box, size, self._params.min_target_px)

    def _too_close(self) -> bool:
        return self._decision is not None and self._decision.too_close

    def _check_lost_timeout(self, now_s: float) -> None:
        if self._modes.give_up(now_s):
            self._target.release()

    def _warnings(self) -> tuple[str, ...]:
        now_s, mode = self._clock.now_s(), self._modes.mode
        search = self._watch.search
        decision = self._decision
        warnings = flight_warnings(
            mode,
            lost_timeout_s=self._params.lost_timeout_s,
            search_left_s=None if search is None else search.left_s(now_s),
            autopilot_warning=None if decision is None else decision.warning,
            holds=self._holds.warnings(
                mode.autonomous, self._modes.state.resume is not None, now_s
            ),
            collection_failure=self._keeper.failure,
            collecting=self._keeper.active,
            grounded=self._holds.grounded,
        )
        if (shown := self._notices.shown(now_s)) is not None:
            warnings.append(shown)
        return tuple(warnings)

    def _collection_status(self) -> CollectionStatus | None:
        return self._keeper.status(self._watch.coverage.coverage)

    def _photo_kept(self, sample: DatasetSample) -> None:
        all_round = self._watch.photo_kept(sample.view_azimuth_rad)
        if all_round is not None:
            self._notices.emit(self._clock.now_s(), NoticeCode.ALL_ROUND, all_round)

    def _collection_failed(self, reason: str) -> None:
        self._notices.emit(
            self._clock.now_s(), NoticeCode.COLLECTION_FAILED, f"Collection stopped: {reason}"
        )
