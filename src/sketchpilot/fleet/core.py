"""`LocalFlight`: one drone's whole flight on the machine that reaches it.

The same `Station` that `sketchpilot serve` puts behind its page (drone, arbiter, 100 Hz
loop, tracking, orbit, collection), its flight log, and the hub that speaks the page's
messages, without the web server: the node adapter (`node.py`) drives it from the bus through the
narrow surface below and nothing else, so that the flight's composition can change
without touching the adapter.

- the page's channel: `connect`, `handle_text`, `disconnect` (one `ClientSession` per
  page client, exactly as the web server's WebSocket does), and `state_json`;
- a pilot on the bus (cmd_vel): `fly` and `let_go`, arbitrated with the page's pilots
  (`PilotBusy` when one of them holds the lease);
- the drone's requests: `takeoff`, `land`, `emergency`, `reset`, and `stop` (hover now,
  autopilot suspended), as the page's buttons do them;
- what the node publishes: `drone`, `sim_pose`, `target_box`.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Callable, Coroutine
from pathlib import Path
from typing import Any

from sketchpilot.clock import Clock
from sketchpilot.command import Command
from sketchpilot.control.arbiter import PilotBusy
from sketchpilot.control.flight_params import FlightParams
from sketchpilot.control.station import StationParams, build_station, tracks_in_thread
from sketchpilot.drone.api import Drone
from sketchpilot.drone.factory import DroneHandle
from sketchpilot.events import EventBus
from sketchpilot.geometry import BoxPx, Pose
from sketchpilot.log.live import FlightLogger
from sketchpilot.sketch import Pad
from sketchpilot.web.app import compose
from sketchpilot.web.auth import Auth, new_token
from sketchpilot.web.messages import EventLevel
from sketchpilot.web.session import ClientSession, HubParams

log = logging.getLogger(__name__)

Task = tuple[str, Callable[[], Coroutine[Any, Any, None]]]
# Who the flight log names for the bus's stop, land and emergency.
_BUS = "the fleet bus"


class LocalFlight:
    """One drone's flight (see the module docstring). Build it with `open`."""

    def __init__(
        self,
        handle: DroneHandle,
        clock: Clock,
        data_dir: Path,
        *,
        speed_limit: float = 0.5,
        kind: str = "sim",
        tracker_seed: int | None = None,
    ) -> None:
        self._handle = handle
        self._clock = clock
        self.raw_drone = handle.drone
        self.logger = FlightLogger(
            data_dir,
            clock,
            metadata={"drone": kind, "node": "fleet"},
        )
        bus = EventBus()
        bus.subscribe(self.logger.on_event)
        # (the default tracker, threaded as `serve` threads it)
        in_thread = tracks_in_thread("default", clock)
        self.station = build_station(
            self.raw_drone,
            clock,
            StationParams(flight=FlightParams(track_in_thread=in_thread)),
            bus=bus,
            collector=self.logger.collector(),
            tracker_seed=tracker_seed,
        )
        assert self.station.flight is not None  # assisted
        self.flight = self.station.flight
        # The web application that compose() also builds is never served here.
        page = compose(
            self.station,
            Auth(new_token()),
            params=HubParams(speed_limit=speed_limit),
            data_dir=data_dir,
        )
        bus.subscribe(page.hub.hear)
        self._hub, self._arbiter = page.hub, self.station.arbiter
        # What the node reads (frames, telemetry, camera); its requests go through the
        # station, which the flight log hears.
        self.drone: Drone = self.raw_drone
        drone = self.raw_drone
        self._tasks: list[Task] = [
            ("station", self.station.run),
            ("video", page.video.run),
            ("hub", page.hub.run),
            ("flight log", lambda: self.logger.run(drone)),
        ]

    # --- life ---------------------------------------------------------------------

    async def open(self) -> None:
        """Connect the drone (it stays landed)."""
        await self.raw_drone.connect()

    async def run(self) -> None:
        """Run the loop, tracking, log and hub until cancelled."""
        async with asyncio.TaskGroup() as group:
            for name, run in self._tasks:
                group.create_task(run(), name=name)

    async def close(self) -> None:
        """Land if airborne, finish the log and the collection, release the drone."""
        await self.station.land_if_flying()
        await self.station.aclose()
        self.logger.close()
        await self.raw_drone.close()

    # --- what the node publishes --------------------------------------------------

    def sim_pose(self) -> Pose | None:
        """The simulator's true pose at the newest frame (None on a real drone)."""
        frame = self.station.last_frame
        truth = None if frame is None else frame.truth
        return None if truth is None else truth.pose

    def target_box(self) -> BoxPx | None:
        track = self.flight.status().track
        return track.box_px if track is not None and track.ok else None

    def state_json(self) -> dict[str, Any]:
        """The page's state message (as JSON fields)."""
        return self._hub.state().to_json()

    # --- the page's channel -------------------------------------------------------

    def connect(self) -> ClientSession:
        return self._hub.connect()

    async def handle_text(self, session: ClientSession, text: str) -> bool:
        return await self._hub.handle_text(session, text)

    def disconnect(self, session: ClientSession) -> None:
        self._hub.disconnect(session)

    # --- a pilot on the bus -------------------------------------------------------

    def fly(self, pilot_id: str, command: Command) -> None:
        """Hold `command` as pilot `pilot_id`, as sticks do (refresh it to keep it); a
        pad whose axes are all zero is let go.

        Raises:
            PilotBusy: a page client holds the pilot lease.
            StrokeClosed: a stop cancelled this pilot's sticks: let go first.
        """
        now_s = self._clock.now_s()
        for pad in Pad:
            if any(getattr(command, axis) != 0.0 for axis in pad.axes):
                self._arbiter.stick(pilot_id, pad, command, now_s)
            elif self._arbiter.pilot(now_s) == pilot_id:
                self._arbiter.end_stroke(pilot_id, pad, now_s)
        self._hub.changed()

    def let_go(self, pilot_id: str) -> None:
        """End `pilot_id`'s strokes (its axes hover) if it is still the pilot."""
        now_s = self._clock.now_s()
        if self._arbiter.pilot(now_s) == pilot_id:
            for pad in Pad:
                self._arbiter.end_stroke(pilot_id, pad, now_s)

    def lease_free_for(self, pilot_id: str) -> bool:
        pilot = self._arbiter.pilot(self._clock.now_s())
        return pilot is None or pilot == pilot_id

    # --- the drone's requests -----------------------------------------------------

    def stop(self, why: str) -> None:
        """Hover now: every stroke ends, the autopilot stops (as the Stop button)."""
        self.station.stop(_BUS)
        self._hub.announce(EventLevel.WARNING, "stop", why)

    async def land(self, why: str) -> None:
        self._hub.announce(EventLevel.WARNING, "stop", why)
        await self.station.land(_BUS)

    async def emergency(self, why: str) -> None:
        self._hub.announce(EventLevel.WARNING, "stop", why)
        await self.station.emergency(_BUS)

    async def takeoff(self, pilot_id: str) -> None:
        """Take off unless a page client pilots (PilotBusy)."""
        if not self.lease_free_for(pilot_id):
            raise PilotBusy(self._arbiter.pilot(self._clock.now_s()) or "")
        await self.station.takeoff(pilot_id)
        self._hub.changed()

    async def reset(self, pilot_id: str) -> None:
        if not self.lease_free_for(pilot_id):
            raise PilotBusy(self._arbiter.pilot(self._clock.now_s()) or "")
        await self.station.reset(pilot_id)
        self._hub.changed()
