"""`GroundStation`: the fleet as the ground station's web server sees it.

It follows the nodes' liveliness tokens (`FleetRegistry`), asks each new node for its
description, reads every node's `state`, relays each drone's camera to the page as
MJPEG (subscribing only while someone watches), and relays each browser of a drone's
page to that node (`node.py`: the page's channel), so that the page flies a remote
drone with the same messages as a local one. The flight itself, its safety and its
pilot lease stay on the node.

Its own liveliness token tells the nodes that a ground station is there; when it goes,
they hover, then land (`safety.py`).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import logging
import secrets
from collections.abc import Callable, Coroutine
from dataclasses import dataclass, field
from typing import Any

import zenoh

from sketchpilot.clock import Clock
from sketchpilot.fleet.bus import Delivery, Inbox
from sketchpilot.fleet.gallery import Fetched, fetch
from sketchpilot.fleet.info import NodeInfo
from sketchpilot.fleet.keys import (
    ALL_PAGE_DOWN,
    DRONE_TOKENS,
    DroneKeys,
    ground_token,
    name_of_token,
    page_key_parts,
)
from sketchpilot.fleet.registry import DroneEntry, FleetRegistry, NodeStatus
from sketchpilot.fleet.ros import MAX_JPEG_BYTES, MAX_STATE_BYTES, BadMessage, RosCodec
from sketchpilot.web.messages import MAX_MESSAGE_BYTES
from sketchpilot.web.video import EncodedFrame, MjpegFanout, mjpeg_part

log = logging.getLogger(__name__)

INFO_TIMEOUT_S = 2.0
INFO_TRIES = 3
PRESS_TIMEOUT_S = 3.0
PRESS_RESEND_S = 0.5
# The page's safety buttons that the fleet list may press for a drone (or all).
FLEET_ACTIONS = ("stop", "land", "emergency")
_EXPRESS = {
    "congestion_control": zenoh.CongestionControl.DROP,
    "priority": zenoh.Priority.INTERACTIVE_HIGH,
    "express": True,
}


@dataclass(eq=False, slots=True)
class RemoteDrone:
    """One node as the ground station holds it: its keys, video, latest state text."""

    keys: DroneKeys
    video: MjpegFanout
    state_text: str | None = None
    frames: int = 0
    video_sub: zenoh.Subscriber[None] | None = None
    clients: dict[str, asyncio.Queue[str]] = field(default_factory=dict)


class GroundStation:
    """The fleet over one Zenoh session (router mode); see the module docstring.

    station_id: this ground station's id in its liveliness token (default: random).
    """

    def __init__(
        self,
        session: zenoh.Session,
        clock: Clock,
        *,
        station_id: str | None = None,
        registry: FleetRegistry | None = None,
    ) -> None:
        self._session = session
        self._clock = clock
        self.station_id = station_id or secrets.token_hex(4)
        self.registry = registry or FleetRegistry()
        self._codec = RosCodec()
        self._drones: dict[str, RemoteDrone] = {}
        self._changed = asyncio.Event()
        self._tasks: set[asyncio.Task[None]] = set()
        self._loop: asyncio.AbstractEventLoop | None = None

    def drone(self, name: str) -> RemoteDrone | None:
        return self._drones.get(name)

    def entries(self) -> tuple[DroneEntry, ...]:
        return self.registry.entries(self._clock.now_s())

    async def wait_changed(self, timeout_s: float) -> None:
        """Return when the fleet changed (a drone came or went), or after timeout_s."""
        # asyncio.timeout, not wait_for: Python 3.11's wait_for can swallow a cancel
        # that meets the event being set, and a caller's loop would not stop.
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(timeout_s):
                await self._changed.wait()
        self._changed.clear()

    # --- life ---------------------------------------------------------------------

    async def run(self) -> None:
        """Declare the token and subscriptions, and follow the fleet until cancelled."""
        loop = self._loop = asyncio.get_running_loop()
        s = self._session
        declared: list[Any] = [
            s.liveliness().declare_token(ground_token(self.station_id)),
            s.liveliness().declare_subscriber(
                DRONE_TOKENS, Inbox(loop, self._on_token, limit_bytes=1024), history=True
            ),
            s.declare_subscriber(
                "*/state", Inbox(loop, self._on_state, limit_bytes=MAX_STATE_BYTES)
            ),
            s.declare_subscriber(
                ALL_PAGE_DOWN, Inbox(loop, self._on_down, limit_bytes=4 * MAX_STATE_BYTES)
            ),
        ]
        try:
            await asyncio.Event().wait()
        finally:
            for drone in self._drones.values():
                self._stop_video(drone)
            for task in self._tasks:
                task.cancel()
            for entity in reversed(declared):
                with contextlib.suppress(zenoh.ZError):
                    entity.undeclare()

    def _spawn(self, coroutine: Coroutine[Any, Any, None]) -> None:
        assert self._loop is not None
        task = self._loop.create_task(coroutine)
        self._tasks.add(task)
        task.add_done_callback(self._tasks.discard)

    # --- discovery ----------------------------------------------------------------

    def _on_token(self, delivery: Delivery) -> None:
        name = name_of_token(delivery.key)
        if name is None:
            return
        present = not delivery.deleted
        was_new = self.registry.token(name, present)
        if name not in self._drones:
            self._drones[name] = RemoteDrone(DroneKeys(name), MjpegFanout(self._clock))
        log.info("drone %s %s", name, "appeared" if present else "is gone")
        if present:
            self._spawn(self._ask_info(name))
        if was_new or not present:
            self._changed.set()

    async def _ask_info(self, name: str) -> None:
        key = DroneKeys(name).info

        def ask() -> NodeInfo | None:
            for reply in self._session.get(key, timeout=INFO_TIMEOUT_S):
                if reply.ok is not None:
                    return NodeInfo.from_json(reply.ok.payload.to_bytes())
            return None

        info = None
        for _ in range(INFO_TRIES):
            try:
                info = await asyncio.to_thread(ask)
            except (ValueError, zenoh.ZError) as exc:
                log.warning("drone %s sent no usable description: %s", name, exc)
                return
            if info is not None:
                break
        if info is None or info.name != name:
            log.warning("drone %s did not describe itself", name)
            return
        self.registry.info(info)
        self._changed.set()

    def _on_state(self, delivery: Delivery) -> None:
        name = delivery.key.split("/", 1)[0]
        drone = self._drones.get(name)
        if drone is None:
            return  # not a drone node of ours (some other ROS topic named state)
        try:
            text = self._codec.decode_string(delivery.payload)
            status = NodeStatus.from_state(text)
        except (BadMessage, ValueError) as exc:
            log.warning("bad state from %s: %s", name, exc)
            return
        drone.state_text = text
        self.registry.status(name, status, self._clock.now_s())

    # --- video --------------------------------------------------------------------

    def watch(self, name: str) -> contextlib.AbstractContextManager[MjpegFanout]:
        """Subscribe to `name`'s camera while inside (the node encodes only then)."""
        drone = self._drones[name]
        return _Watching(self, drone)

    def _start_video(self, drone: RemoteDrone) -> None:
        if drone.video_sub is not None:
            return
        assert self._loop is not None

        def on_image(delivery: Delivery) -> None:
            try:
                _, jpeg = self._codec.decode_image(delivery.payload)
            except BadMessage as exc:
                log.warning("bad image from %s: %s", drone.keys.name, exc)
                return
            drone.frames += 1
            now_s = self._clock.now_s()
            drone.video.publish(EncodedFrame(drone.frames, now_s, mjpeg_part(jpeg), 0, 0))

        drone.video_sub = self._session.declare_subscriber(
            drone.keys.image, Inbox(self._loop, on_image, limit_bytes=MAX_JPEG_BYTES + 4096)
        )

    def _stop_video(self, drone: RemoteDrone) -> None:
        if drone.video_sub is not None:
            with contextlib.suppress(zenoh.ZError):
                drone.video_sub.undeclare()
            drone.video_sub = None

    # --- the page's channel -------------------------------------------------------

    def open_client(self, name: str) -> PageLink:
        """A relay for one browser of `name`'s page (close it when the browser goes).

        Raises:
            KeyError: no such drone.
        """
        drone = self._drones[name]
        client_id = secrets.token_hex(6)
        inbox: asyncio.Queue[str] = asyncio.Queue(maxsize=256)
        drone.clients[client_id] = inbox
        up = self._session.declare_publisher(drone.keys.page_up(client_id), **_EXPRESS)  # type: ignore[arg-type]

        def close() -> None:
            drone.clients.pop(client_id, None)
            with contextlib.suppress(zenoh.ZError):
                up.delete()
                up.undeclare()

        link = PageLink(client_id, inbox, up, close)
        up.put(b"")
        return link

    def _on_down(self, delivery: Delivery) -> None:
        parts = page_key_parts(delivery.key)
        if parts is None:
            return
        drone = self._drones.get(parts[0])
        inbox = drone.clients.get(parts[1]) if drone is not None else None
        if inbox is None:
            return
        if inbox.full():
            inbox.get_nowait()  # a slow browser loses the oldest message, as on a node
        inbox.put_nowait(delivery.payload.decode("utf-8", errors="replace"))

    async def fetch(self, name: str, path: str) -> Fetched:
        """GET a gallery path (with its query) from `name`'s node."""
        return await asyncio.to_thread(fetch, self._session, name, path)

    async def press(self, name: str, action: str) -> None:
        """Press a safety button (stop, land, emergency) of `name`'s page.

        Raises:
            ValueError: not one of FLEET_ACTIONS. KeyError: no such drone.
        """
        if action not in FLEET_ACTIONS:
            raise ValueError(f"the fleet list presses {', '.join(FLEET_ACTIONS)}, not {action!r}")
        link = self.open_client(name)
        button = json.dumps({"type": "button", "action": action})
        try:
            link.send(json.dumps({"type": "settings", "name": "Ground station"}))
            link.send(button)
            # The node announces every press to its page clients: wait for that (the
            # node closes the client only after what it sent, in any case). The bus
            # may drop a message when busy: stop and land (which may be pressed twice)
            # are sent again until announced; emergency once.
            with contextlib.suppress(TimeoutError):
                async with asyncio.timeout(PRESS_TIMEOUT_S):
                    while not await _announced(link.inbox, action, PRESS_RESEND_S):
                        if action != "emergency":
                            link.send(button)
        finally:
            link.close()


async def _announced(inbox: asyncio.Queue[str], action: str, within_s: float) -> bool:
    """Whether the node announces `action` within `within_s` (other messages skipped)."""
    with contextlib.suppress(TimeoutError):
        async with asyncio.timeout(within_s):
            while True:
                message = json.loads(await inbox.get())
                if message.get("type") == "event" and message.get("code") == action:
                    return True
    return False


@dataclass(eq=False, slots=True)
class PageLink:
    """One browser's relay to a node: `send` its messages, read the node's from `inbox`."""

    client_id: str
    inbox: asyncio.Queue[str]
    _up: zenoh.Publisher
    close: Callable[[], None]

    def send(self, text: str) -> bool:
        """Relay one page message; False when it is too big (it is then not sent)."""
        if len(text) > MAX_MESSAGE_BYTES:
            return False
        self._up.put(text)
        return True


class _Watching(contextlib.AbstractContextManager[MjpegFanout]):
    def __init__(self, station: GroundStation, drone: RemoteDrone) -> None:
        self._station, self._drone = station, drone

    def __enter__(self) -> MjpegFanout:
        self._station._start_video(self._drone)
        return self._drone.video

    def __exit__(self, *exc: object) -> None:
        # The fanout counts its viewers inside stream(); we count watchers here.
        if self._drone.video.viewers == 0:
            self._station._stop_video(self._drone)
