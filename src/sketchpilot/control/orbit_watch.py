"""What the flight keeps about an orbit besides the autopilot: the search after a loss,
the view coverage of the photos kept so far, and what to tell the user.

`Flight` owns one `OrbitWatch` and calls it at the orbit's moments (framed, lost, found
again, done, given up); the watch answers with the command to fly while searching and
the texts for the page. Pure: the time is an argument.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sketchpilot.command import PartialCommand
from sketchpilot.control.autopilot import Autopilot
from sketchpilot.control.orbit import OrbitPhase
from sketchpilot.control.orbit_search import OrbitSearch
from sketchpilot.dataset.stats import COVERAGE_BINS, azimuth_bin
from sketchpilot.drone.api import Telemetry
from sketchpilot.geometry import BoxPx

# The page says the object has been photographed all round from this coverage on.
ALL_ROUND_COVERAGE = 0.9
# During a search the tracker must be on the target this many frames in a row before the
# orbit goes on: a tracker that flickers on a half-hidden target would otherwise start
# and stop the circling frame after frame.
FOUND_FRAMES = 5
# A loss this close (degrees of the orbit) to where the target was lost before, once a
# search had found it again, means something in the way: the search passes it first,
# circling on blind PASS_DEG round the target, for at most COAST_S seconds. The vase of
# `serve --sim-scene obstacle` hides the ball for about 22 degrees of a 0.9 m orbit,
# and the tracker tells the loss some 4 degrees into that; the drone drifts on a few
# degrees while it stops, and each 10 degrees flown blind is a side not photographed
# (too short a pass is worse: a tracker started afresh on a hidden target learns what
# hides it). A wider obstacle needs a wider pass: the drone cannot see how wide it is.
REPEAT_LOSS_DEG = 15.0
PASS_DEG = 22.0
COAST_S = 8.0
# Before the fence has placed the target the pass has no band to keep to and no target
# to face (it flies the circling command as it was): it stops sooner, as a strafe of up
# to 0.3 m/s for 8 s would cross 2.4 m of the room blind.
UNFENCED_COAST_S = 4.0
# The blind pass strafes at least COAST_MIN_ROLL (0.16 m/s on the AR.Drone: PASS_DEG
# of a 0.9 m orbit in about 2 s; the orbit's own strafe, still ramping up after a
# search, can be far less) and at most COAST_MAX_ROLL (0.3 m/s): a circling command
# taken while the tracker was sliding off the target can be far more.
COAST_MIN_ROLL = 0.08
COAST_MAX_ROLL = 0.15
# A search that its tracker has not ended this long after its start, with the drone
# hovering where the search goes, starts the tracker afresh on where the orbit's fence
# says the target stands (before the fence is placed: the box it saw the target in
# there). A tracker that lost the target against a new background, or that learnt some
# of what hid it, may never find it by itself; after a blind pass it is started afresh
# as soon as the drone hovers, for the same reason.
RESELECT_AFTER_S = 2.0
# How far an orbit may go on past its angle while the photos miss some sides (the
# first sides, flown while the strafe found its speed, are the likely gaps).
ORBIT_EXTRA_DEG = 45.0


@dataclass(frozen=True, slots=True)
class Coverage:
    """The photos kept in this collection so far: how many and from how many sides.

    photos: images kept. covered_bins: of the 36 azimuth bins of 10 degrees around the
    target (`sketchpilot.dataset.stats`), how many hold a photo; coverage: that share.
    """

    photos: int = 0
    covered_bins: int = 0

    @property
    def coverage(self) -> float:
        return self.covered_bins / COVERAGE_BINS

    @property
    def all_round(self) -> bool:
        return self.coverage >= ALL_ROUND_COVERAGE


class OrbitWatch:
    """Search, coverage and messages for the orbits of one flight."""

    def __init__(self) -> None:
        self._bins: set[int] = set()
        self._photos = 0
        self._said_all_round = False
        self._ok_frames = 0
        self._resumed_at_deg: float | None = None
        self._lost_at_deg: float | None = None
        self._circling: PartialCommand | None = None
        self.search: OrbitSearch | None = None

    # --- coverage --------------------------------------------------------------------

    def reset_coverage(self) -> None:
        """A new collection: nothing photographed yet."""
        self._bins.clear()
        self._photos = 0
        self._said_all_round = False

    @property
    def coverage(self) -> Coverage:
        return Coverage(self._photos, len(self._bins))

    def photo_kept(self, view_azimuth_rad: float | None) -> str | None:
        """A photo was kept, seen from this azimuth round the target (None: unknown).

        Returns the "photographed all round" text the first time the coverage gets there.
        """
        self._photos += 1
        if view_azimuth_rad is not None and math.isfinite(view_azimuth_rad):
            self._bins.add(azimuth_bin(view_azimuth_rad))
        cover = self.coverage
        if cover.all_round and not self._said_all_round:
            self._said_all_round = True
            return (
                f"Photographed all round: {cover.photos} photos from {cover.covered_bins} of "
                f"{COVERAGE_BINS} directions ({cover.coverage:.0%} view coverage)."
            )
        return None

    # --- the search after a loss ----------------------------------------------------------

    def lost(
        self, autopilot: Autopilot, now_s: float, last_command: PartialCommand | None = None
    ) -> str | None:
        """The target was lost: start a search if an orbit was on. Returns what to say.

        last_command: the orbit's last command. At a first loss it is kept: a repeated
        loss circles on past the obstacle with it (the command of the orbit found again
        is still ramping up its turn, too slow to get past).
        """
        last = autopilot.last_seen
        status = autopilot.orbit_status()
        if status is None or last is None:
            self.search = None
            return None
        autopilot.pause_orbit()
        p = autopilot.params
        # Back off a little, but never past the radius limit (walls may be there).
        room_m = 0.0 if status.radius_m is None else status.max_radius_m - status.radius_m
        resumed, previous = self._resumed_at_deg, self._lost_at_deg
        self._lost_at_deg = status.turned_deg
        coast = None
        # Lost again where it was lost before (the search went back to where it saw the
        # target, so where the orbit went on is further back than that).
        again = previous if previous is not None else resumed
        if (
            resumed is not None
            and again is not None
            and (abs(status.turned_deg - again) < REPEAT_LOSS_DEG)
        ):
            circling = self._circling or last_command
            if circling is not None and circling.roll:
                size = min(max(abs(circling.roll), COAST_MIN_ROLL), COAST_MAX_ROLL)
                coast = PartialCommand(
                    math.copysign(size, circling.roll), 0.0, 0.0, circling.yaw_rate
                )
        else:
            self._circling = last_command if status.phase is OrbitPhase.CIRCLING else None
        self._resumed_at_deg = None
        fenced = autopilot.fence is not None and autopilot.fence.target_m is not None
        self.search = OrbitSearch(
            last,
            now_s,
            search_s=p.orbit.search_s,
            backoff_m=min(p.orbit.search_backoff_m, max(0.0, room_m)),
            min_altitude_m=p.min_altitude_m,
            max_altitude_m=p.max_altitude_m,
            coast=coast,
            coast_s=COAST_S if fenced else UNFENCED_COAST_S,
            pass_rad=math.radians(PASS_DEG),
            odometer=autopilot.odometer,
            fence=autopilot.fence,
        )
        if coast is not None:
            return (
                f"Lost the target again after {status.turned_deg:.0f} degrees, where it was "
                f"lost before: something is in the way. Circling on {PASS_DEG:g} degrees "
                "past it to find it on the other side, then searching."
            )
        if status.phase is OrbitPhase.FRAMING:
            where = "Lost the target while framing it, before circling: turning"
        else:
            where = (
                f"Lost the target after {status.turned_deg:.0f} degrees of the orbit: "
                "stopped circling, turning"
            )
        return (
            f"{where} back to where it was last seen and backing off a little to find it "
            f"again (up to {p.orbit.search_s:g} s)."
        )

    def reselect(
        self, autopilot: Autopilot, telemetry: Telemetry | None, image_size_px: tuple[int, int]
    ) -> BoxPx | None:
        """Once a search, RESELECT_AFTER_S into it (at once after a blind pass), with
        the drone where the search hovers (`OrbitSearch.settled`): the box to start the
        tracker afresh on, or None. Where the fence says the target is (the tracker's
        own box may have shrunk or grown onto something else before it was lost);
        before the fence is placed, the box it was seen in there, made smaller by the
        back-off."""
        search = self.search
        if search is None or telemetry is None or search.reselected:
            return None
        wait_s = 0.0 if search.coast is not None else RESELECT_AFTER_S
        if telemetry.time_s < search.coast_end_s + wait_s or not search.settled(telemetry):
            return None
        search.reselected = True
        expected = self._expected_box(autopilot, search, telemetry, image_size_px)
        if expected is not None or search.coast is not None:
            return expected
        seen, range_m = search.last.box_px, search.last.range_m
        if seen is None:
            return None
        scale = 1.0 if range_m is None else range_m / (range_m + search.backoff_m)
        box = BoxPx.from_center(seen.cx, seen.cy, seen.w * scale, seen.h * scale)
        return box.clipped(*image_size_px)

    @staticmethod
    def _expected_box(
        autopilot: Autopilot,
        search: OrbitSearch,
        telemetry: Telemetry,
        image_size_px: tuple[int, int],
    ) -> BoxPx | None:
        fence = autopilot.fence
        here = autopilot.odometer.position_m
        distance = None if fence is None else fence.distance_m(here)
        if fence is None or distance is None or distance <= 0:
            return None
        rise_m = search.last.target_altitude_m - telemetry.altitude_m
        above_axis = math.atan2(rise_m, distance) + telemetry.pitch_rad
        width_px = image_size_px[0]
        focal_px = width_px / 2 / math.tan(math.radians(autopilot.params.camera_hfov_deg) / 2)
        return fence.expected_box(here, telemetry.yaw_rad, above_axis, focal_px, image_size_px)

    def seen(self, ok: bool, time_s: float | None = None) -> bool:
        """One tracked frame's verdict: whether the target counts as found (at once
        outside a search; during one, FOUND_FRAMES good frames in a row once the search
        is ready for them, `OrbitSearch.ready`, at the frame's time_s)."""
        search = self.search
        if search is not None and time_s is not None and not search.ready(time_s):
            ok = False
        self._ok_frames = self._ok_frames + 1 if ok else 0
        return ok and (self.search is None or self._ok_frames >= FOUND_FRAMES)

    def command(self, telemetry: Telemetry | None) -> PartialCommand | None:
        """The search's command while lost (None when no search is on: hover)."""
        return None if self.search is None else self.search.command(telemetry)

    def search_left_s(self, now_s: float) -> float | None:
        return None if self.search is None else self.search.left_s(now_s)

    def found(self, autopilot: Autopilot) -> str | None:
        """The tracker found the target again: the orbit resumes. Returns what to say."""
        if self.search is None:
            return None
        passed_rad = self.search.turned_rad
        self.search = None
        autopilot.resume_orbit(passed_rad)
        status = autopilot.orbit_status()
        turned = 0.0 if status is None else status.turned_deg
        self._resumed_at_deg = turned
        return f"Found the target again: going on with the orbit from {turned:.0f} degrees."

    def gave_up(self, turned_deg: float, search_s: float) -> str:
        """The search ran out: what happened and what to try."""
        self.search = None
        cover = self.coverage
        photos = (
            f" The {cover.photos} photos kept so far cover {cover.coverage:.0%} of the views."
            if cover.photos
            else ""
        )
        return (
            f"Orbit stopped: the target was lost after {turned_deg:.0f} degrees and not found "
            f"again in {search_s:g} s of searching where it was last seen. You fly now: "
            "fly to where you can see it clearly, draw a box around it again and press "
            f"Orbit to go on.{photos}"
        )

    def framed_text(self, autopilot: Autopilot) -> str:
        """The orbit framed the target and starts circling."""
        status = autopilot.orbit_status()
        if status is None or status.radius_m is None:
            return "Target framed: circling it."
        return f"Target framed, about {status.radius_m:.1f} m away: circling it."

    def may_end(self, autopilot: Autopilot, collecting: bool) -> bool:
        """An orbit that reached its angle ends, unless photos are still missing from some
        sides: then it goes on for up to ORBIT_EXTRA_DEG more to fill them."""
        status = autopilot.orbit_status()
        if status is None or not collecting or self.coverage.coverage >= 1.0:
            return True
        angle = status.angle_deg if status.angle_deg is not None else 0.0
        return status.turned_deg >= angle + ORBIT_EXTRA_DEG

    def done_text(self, turned_deg: float, collecting: bool) -> str:
        """The orbit reached its angle."""
        if not collecting:
            return f"Orbit complete ({turned_deg:.0f} degrees): tracking the target."
        cover = self.coverage
        if cover.all_round:
            return (
                f"Orbit complete: the target is photographed all round ({cover.photos} "
                f"photos, {cover.coverage:.0%} view coverage)."
            )
        return (
            f"Orbit complete, but the photos cover only {cover.coverage:.0%} of the views "
            f"({cover.photos} photos): press Orbit again to fill the gaps, or slow the "
            "orbit down."
        )
