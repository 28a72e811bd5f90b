"""`FleetNode`: one drone's topics on the bus, joined to its `LocalFlight`.

Published (CDR, `ros.py`; keys `keys.py`): the camera as JPEG `CompressedImage`
(paced to `video_max_fps`, encoded in a worker thread and only while someone
subscribes, each under 60 kB, dropped rather than queued), `camera_info` (1 Hz),
`odom` and `imu` (each telemetry sample, at most `telemetry_max_hz`), `battery`
(1 Hz), `target` and `state` (`state_rate_hz`; the page's state message as JSON).

Obeyed: `cmd_vel` (a pilot named "cmd_vel" beside the page's pilots, held for 0.5 s
after each Twist), `takeoff`, `land`, `emergency`, `reset`. Land and emergency always
act; take-off and reset wait while a page client pilots. A payload that is not valid
for its topic, or too big, is dropped, counted (`state`'s `bus_dropped`) and logged.

The page's channel: the ground station relays each browser of this drone's page as
one client (`page/<id>/up`: an empty payload opens it, text is a page message, a
DELETE closes it); the answers go back on `page/<id>/down`. A client silent for
`page_idle_s` is closed (the browser pings every second).

Safety on the node alone (`safety.py`): when the last ground station's token goes,
every page client is closed and the drone hovers; it lands `land_after_s` later unless
a ground station is back.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
import time
from collections.abc import Callable, Coroutine
from dataclasses import dataclass, field
from typing import Any

import zenoh

from sketchpilot.clock import Clock
from sketchpilot.control.arbiter import PilotBusy
from sketchpilot.drone.api import Telemetry
from sketchpilot.errors import CommandRejected, LinkLost, SketchpilotError
from sketchpilot.fleet.bus import BusDrops, Delivery, Inbox
from sketchpilot.fleet.core import LocalFlight
from sketchpilot.fleet.info import NodeInfo
from sketchpilot.fleet.keys import GROUND_TOKENS, DroneKeys, ros2dds_tokens
from sketchpilot.fleet.relay import PageClients
from sketchpilot.fleet.ros import (
    MAX_COMMAND_BYTES,
    MAX_JPEG_BYTES,
    BadMessage,
    OdomPose,
    RosCodec,
    bounded_jpeg,
    dead_reckon,
)
from sketchpilot.fleet.safety import GroundAction, GroundWatch, GroundWatchParams, TwistWatchdog
from sketchpilot.web.messages import MAX_MESSAGE_BYTES

log = logging.getLogger(__name__)

CMD_VEL_PILOT = "cmd_vel"
_TICK_S = 0.05
_DROP = zenoh.CongestionControl.DROP


@dataclass(frozen=True, slots=True)
class NodeParams:
    """video_max_fps: camera frames published per second at most (1-60).
    jpeg_quality: 30-95 (lowered per frame when a frame would pass 60 kB).
    state_rate_hz: state and target messages per second (1-50).
    telemetry_max_hz: odometry and IMU messages per second at most (1-200).
    page_idle_s: a page client silent this long is closed. cmd_vel_timeout_s: a
    Twist flies this long. ground: what happens without a ground station.

    Raises:
        ValueError: a value out of its range.
    """

    video_max_fps: float = 30.0
    jpeg_quality: int = 80
    state_rate_hz: float = 5.0
    telemetry_max_hz: float = 50.0
    page_idle_s: float = 10.0
    cmd_vel_timeout_s: float = 0.5
    ground: GroundWatchParams = field(default_factory=GroundWatchParams)

    def __post_init__(self) -> None:
        for name, low, high in (
            ("video_max_fps", 1, 60),
            ("state_rate_hz", 1, 50),
            ("telemetry_max_hz", 1, 200),
            ("page_idle_s", 1, 3600),
            ("cmd_vel_timeout_s", 0.05, 10),
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"{name} must be a number, got {value!r}")
            if not low <= value <= high:
                raise ValueError(f"{name} must be {low}-{high}, got {value!r}")
        if not 30 <= self.jpeg_quality <= 95:
            raise ValueError(f"jpeg_quality must be 30-95, got {self.jpeg_quality!r}")


class FleetNode:
    """The drone's topics, page channel and safety on the bus (see the module docstring).

    stamp_ns: the time for message headers (ROS stamps are wall-clock nanoseconds).
    """

    def __init__(
        self,
        flight: LocalFlight,
        session: zenoh.Session,
        info: NodeInfo,
        clock: Clock,
        params: NodeParams | None = None,
        *,
        stamp_ns: Callable[[], int] = time.time_ns,
    ) -> None:
        self._flight = flight
        self._session = session
        self._info = info
        self._clock = clock
        self._params = params or NodeParams()
        self._stamp_ns = stamp_ns
        self._keys = DroneKeys(info.name)
        self._codec = RosCodec()
        self.drops = BusDrops(clock)
        self.ground = GroundWatch(self._params.ground)
        self._twist = TwistWatchdog(self._params.cmd_vel_timeout_s)
        self._twist_held = False
        self._pages = PageClients(
            flight, session, self._keys, clock, self.drops, self._params.page_idle_s
        )
        self._requests: set[asyncio.Task[None]] = set()
        self.frames_published = 0

    # --- life ---------------------------------------------------------------------

    async def run(self) -> None:
        """Declare everything on the bus and serve until cancelled."""
        loop = asyncio.get_running_loop()
        s, k = self._session, self._keys

        def publisher(key: str, priority: zenoh.Priority, express: bool = False) -> zenoh.Publisher:
            return s.declare_publisher(
                key, congestion_control=_DROP, priority=priority, express=express
            )

        self._pub = {
            "image": publisher(k.image, zenoh.Priority.DATA_LOW),
            "camera_info": publisher(k.camera_info, zenoh.Priority.DATA),
            "odom": publisher(k.odom, zenoh.Priority.DATA),
            "imu": publisher(k.imu, zenoh.Priority.DATA),
            "battery": publisher(k.battery, zenoh.Priority.DATA),
            "target": publisher(k.target, zenoh.Priority.DATA),
            "state": publisher(k.state, zenoh.Priority.DATA),
        }
        info_reply = self._info.to_json()

        def answer(query: zenoh.Query) -> None:
            query.reply(query.key_expr, info_reply)

        def inbox(handler: Callable[[Delivery], None], limit: int) -> Inbox:
            return Inbox(loop, handler, limit_bytes=limit, on_oversize=self._oversize)

        commands: list[tuple[str, Callable[[Delivery], None]]] = [
            (k.cmd_vel, self._on_cmd_vel),
            (k.takeoff, self._request(k.takeoff, self._takeoff)),
            (k.land, self._request(k.land, self._land)),
            (k.emergency, self._request(k.emergency, self._emergency)),
            (k.reset, self._request(k.reset, self._reset)),
        ]
        # The token last: whoever sees it can ask for the description at once.
        declared: list[Any] = [
            s.declare_queryable(k.info, answer, complete=True),
            *(s.declare_subscriber(key, inbox(h, MAX_COMMAND_BYTES)) for key, h in commands),
            s.declare_subscriber(k.all_page_up, inbox(self._pages.on_up, MAX_MESSAGE_BYTES)),
            s.liveliness().declare_subscriber(
                GROUND_TOKENS, inbox(self._on_ground, 1024), history=True
            ),
            *self._pub.values(),
            *(s.liveliness().declare_token(t) for t in ros2dds_tokens(str(s.zid()), k)),
            s.liveliness().declare_token(k.token),
        ]
        try:
            async with asyncio.TaskGroup() as group:
                for name, run in self._runs():
                    group.create_task(run(), name=name)
        finally:
            self._pages.close_all()
            for task in self._requests:
                task.cancel()
            for entity in reversed(declared):
                with contextlib.suppress(zenoh.ZError):
                    entity.undeclare()

    def _runs(self) -> list[tuple[str, Callable[[], Coroutine[Any, Any, None]]]]:
        return [
            ("camera", self._camera),
            ("telemetry", self._telemetry),
            ("state", self._state),
            ("watchdogs", self._watchdogs),
        ]

    def _oversize(self, key: str, size: int) -> None:
        self.drops.drop(key, f"{size} bytes is too big")

    # --- published ----------------------------------------------------------------

    async def _camera(self) -> None:
        gap_s = 1.0 / self._params.video_max_fps
        # A frame a little early still goes: camera and pacing clocks jitter.
        last_s = -math.inf
        pub = self._pub["image"]
        try:
            async for frame in self._flight.drone.frames():
                now_s = self._clock.now_s()
                if now_s - last_s < 0.8 * gap_s or not pub.matching_status:
                    continue
                last_s = now_s
                try:
                    jpeg = await asyncio.to_thread(
                        bounded_jpeg, frame.image, self._params.jpeg_quality
                    )
                except ValueError as exc:
                    log.warning("frame %d not published: %s", frame.frame_id, exc)
                    continue
                if jpeg is None:
                    log.warning(
                        "frame %d not published: over %d bytes", frame.frame_id, MAX_JPEG_BYTES
                    )
                    continue
                pub.put(self._codec.encode_image(jpeg, self._stamp_ns()))
                self.frames_published += 1
        except LinkLost as exc:
            log.warning("camera ended: %s", exc)

    async def _telemetry(self) -> None:
        gap_s = 1.0 / self._params.telemetry_max_hz
        last_s = battery_s = -math.inf
        reckoned = OdomPose(0.0, 0.0, 0.0, 0.0)
        previous: Telemetry | None = None
        try:
            async for telemetry in self._flight.drone.telemetry():
                reckoned = dead_reckon(reckoned, previous, telemetry)
                previous = telemetry
                now_s = self._clock.now_s()
                if now_s - last_s < gap_s:
                    continue
                last_s = now_s
                p = self._flight.sim_pose()
                pose = reckoned
                if p is not None:
                    # The simulator knows where the drone is: odometry without drift.
                    pose = OdomPose(p.x_m, p.y_m, p.z_m, p.yaw_rad)
                stamp = self._stamp_ns()
                self._pub["odom"].put(self._codec.encode_odometry(pose, telemetry, stamp))
                self._pub["imu"].put(self._codec.encode_imu(telemetry, stamp))
                if now_s - battery_s >= 1.0:
                    battery_s = now_s
                    self._pub["battery"].put(
                        self._codec.encode_battery(telemetry.battery_pct, stamp)
                    )
        except LinkLost as exc:
            log.warning("telemetry ended: %s", exc)

    async def _state(self) -> None:
        period_s = 1.0 / self._params.state_rate_hz
        camera = self._flight.drone.camera
        info_s = -math.inf
        while True:
            now_s = self._clock.now_s()
            state = self._flight.state_json()
            state["bus_dropped"] = self.drops.total
            state["ground_station"] = self.ground.connected
            self._pub["state"].put(self._codec.encode_state(state))
            self._pub["target"].put(
                self._codec.encode_target(
                    self._flight.target_box(), camera.width_px, camera.height_px
                )
            )
            if now_s - info_s >= 1.0:
                info_s = now_s
                self._pub["camera_info"].put(
                    self._codec.encode_camera_info(camera, self._stamp_ns())
                )
            await self._clock.sleep(period_s)

    # --- obeyed -------------------------------------------------------------------

    def _on_cmd_vel(self, delivery: Delivery) -> None:
        try:
            command = self._codec.decode_twist(delivery.payload)
        except BadMessage as exc:
            self.drops.drop(delivery.key, str(exc))
            return
        self._twist.on_twist(command, self._clock.now_s())
        self._apply_twist(fresh=True)

    def _apply_twist(self, *, fresh: bool = False) -> None:
        """Fly the held cmd_vel; a refusal is counted for a fresh message only (the
        watchdog re-applies the held one 20 times a second)."""
        command = self._twist.command(self._clock.now_s())
        if command is None:
            if self._twist_held:
                self._twist_held = False
                self._flight.let_go(CMD_VEL_PILOT)
            return
        try:
            self._flight.fly(CMD_VEL_PILOT, command)
        except PilotBusy:
            if fresh:
                self.drops.drop(self._keys.cmd_vel, "a page client is piloting")
            return
        except CommandRejected as exc:
            # A stop cancelled it: it stays dead until cmd_vel pauses or sends zeros.
            if fresh:
                self.drops.drop(self._keys.cmd_vel, str(exc))
            return
        self._twist_held = True

    def _request(
        self, key: str, action: Callable[[], Coroutine[Any, Any, None]]
    ) -> Callable[[Delivery], None]:
        def handle(delivery: Delivery) -> None:
            try:
                self._codec.decode_empty(delivery.payload)
            except BadMessage as exc:
                self.drops.drop(key, str(exc))
                return
            task = asyncio.get_running_loop().create_task(self._act(key, action))
            self._requests.add(task)
            task.add_done_callback(self._requests.discard)

        return handle

    async def _act(self, key: str, action: Callable[[], Coroutine[Any, Any, None]]) -> None:
        try:
            await action()
        except PilotBusy:
            self.drops.drop(key, "a page client is piloting")
        except SketchpilotError as exc:
            log.warning("%s refused: %s", key, exc)

    async def _takeoff(self) -> None:
        await self._flight.takeoff(CMD_VEL_PILOT)

    async def _land(self) -> None:
        await self._flight.land("Landing: asked on the bus.")

    async def _emergency(self) -> None:
        await self._flight.emergency("Emergency: asked on the bus.")

    async def _reset(self) -> None:
        await self._flight.reset(CMD_VEL_PILOT)

    # --- safety -------------------------------------------------------------------

    def _on_ground(self, delivery: Delivery) -> None:
        now_s = self._clock.now_s()
        if not delivery.deleted:
            self.ground.appeared(delivery.key, now_s)
            return
        if self.ground.vanished(delivery.key, now_s) is GroundAction.HOVER:
            self._pages.close_all()
            land_s = self._params.ground.land_after_s
            log.warning("no ground station: hovering, landing in %g s unless one comes", land_s)
            self._flight.stop(
                f"The ground station is gone: hovering, landing in {land_s:g} s unless it is back."
            )

    async def _watchdogs(self) -> None:
        while True:
            await self._clock.sleep(_TICK_S)
            try:
                await self._watch(self._clock.now_s())
            except Exception:
                # The safety loop must outlive any bug below it.
                log.exception("the node's watchdogs failed; going on")

    async def _watch(self, now_s: float) -> None:
        self._apply_twist()
        telemetry = self._flight.drone.last_telemetry
        airborne = telemetry is not None and telemetry.state.airborne
        if self.ground.check(now_s, airborne) is GroundAction.LAND:
            log.warning("no ground station for %g s: landing", self._params.ground.land_after_s)
            with contextlib.suppress(SketchpilotError):
                await self._flight.land("No ground station: landing.")
        self._pages.expire(now_s)
