"""The ground station's view of the fleet: which drones exist and whether we hear them (pure).

A drone enters the registry when its node's liveliness token appears (or its first
state message arrives), and stays listed for the rest of the session. Its link is:

- `connecting`: the token is there, no state message yet;
- `ok`: the token is there and its last state message is at most `silence_s` old;
- `link lost`: its token went (the node quit or died: Zenoh tells within the lease,
  about 2 s for a silent network, at once for a closed connection), or it has sent no
  state for `silence_s` (a node whose loop hangs while its session lives).

Fed by the ground station with the time; never reads a clock.
"""

from __future__ import annotations

import enum
import json
import math
from dataclasses import dataclass
from typing import Any

from sketchpilot.fleet.info import NodeInfo
from sketchpilot.fleet.keys import check_name

# The node sends its state 5 times a second: 2 s of silence is 10 missed in a row.
DEFAULT_SILENCE_S = 2.0


class Link(enum.Enum):
    CONNECTING = "connecting"
    OK = "ok"
    LOST = "link lost"


@dataclass(frozen=True, slots=True)
class NodeStatus:
    """What the fleet list shows of one node's state message.

    drone_state: the drone's state ("landed", "flying", ...). battery_pct: 0-100 or None.
    mode: the flight mode ("MANUAL", "TRACKING", ...). pilot: the pilot's name or None.
    """

    drone_state: str
    battery_pct: float | None
    mode: str
    pilot: str | None

    @classmethod
    def from_state(cls, text: str) -> NodeStatus:
        """The fields of a node's state JSON (the page's `state` message).

        Raises:
            ValueError: not JSON, or a field of the wrong type.
        """
        try:
            data: Any = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ValueError(f"the state is not JSON: {exc}") from None
        if not isinstance(data, dict):
            raise ValueError("the state is not a JSON object")
        state, mode = data.get("drone_state"), data.get("mode", "MANUAL")
        battery, pilot = data.get("battery_pct"), data.get("pilot")
        if not isinstance(state, str) or not isinstance(mode, str):
            raise ValueError("the state's drone_state and mode must be texts")
        if battery is not None and (
            isinstance(battery, bool)
            or not isinstance(battery, (int, float))
            or not math.isfinite(battery)
        ):
            raise ValueError(f"the state's battery_pct must be a number, got {battery!r}")
        name = pilot.get("name") if isinstance(pilot, dict) else None
        return cls(
            drone_state=state[:32],
            battery_pct=None if battery is None else float(battery),
            mode=mode[:32],
            pilot=name[:64] if isinstance(name, str) else None,
        )


@dataclass(frozen=True, slots=True)
class DroneEntry:
    """One drone of the fleet list, as of `now_s`."""

    name: str
    info: NodeInfo | None
    status: NodeStatus | None
    link: Link
    status_age_s: float | None

    def to_json(self) -> dict[str, Any]:
        info, status = self.info, self.status
        return {
            "name": self.name,
            "kind": info.kind if info is not None else None,
            "camera_width_px": info.camera_width_px if info is not None else None,
            "camera_height_px": info.camera_height_px if info is not None else None,
            "drone_state": status.drone_state if status is not None else None,
            "battery_pct": status.battery_pct if status is not None else None,
            "mode": status.mode if status is not None else None,
            "pilot": status.pilot if status is not None else None,
            "link": self.link.value,
        }


@dataclass(slots=True)
class _Node:
    token: bool = False
    info: NodeInfo | None = None
    status: NodeStatus | None = None
    status_s: float = -math.inf


class FleetRegistry:
    """Drones by name, with their link as of the time asked (see the module docstring)."""

    def __init__(self, silence_s: float = DEFAULT_SILENCE_S) -> None:
        if not (math.isfinite(silence_s) and silence_s > 0):
            raise ValueError(f"silence_s must be positive, got {silence_s!r}")
        self._silence_s = silence_s
        self._nodes: dict[str, _Node] = {}

    def __contains__(self, name: object) -> bool:
        return name in self._nodes

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(sorted(self._nodes))

    def _node(self, name: str) -> _Node:
        node = self._nodes.get(name)
        if node is None:
            node = self._nodes[check_name(name)] = _Node()
        return node

    def token(self, name: str, present: bool) -> bool:
        """A node's token appeared (present) or went. True when the drone is new.

        Raises:
            ValueError: a name that is not a drone name.
        """
        new = name not in self._nodes
        node = self._node(name)
        node.token = present
        if not present:
            node.status_s = -math.inf  # what it said last is no longer news
        return new

    def info(self, info: NodeInfo) -> None:
        self._node(info.name).info = info

    def status(self, name: str, status: NodeStatus, now_s: float) -> bool:
        """A state message from `name` arrived at `now_s`. True when the drone is new."""
        new = name not in self._nodes
        node = self._node(name)
        node.status, node.status_s = status, now_s
        if new:
            # State without a token yet: the token's PUT is on its way.
            node.token = True
        return new

    def link(self, name: str, now_s: float) -> Link:
        node = self._nodes.get(name)
        if node is None or not node.token:
            return Link.LOST
        if node.status_s == -math.inf:
            return Link.CONNECTING
        return Link.OK if now_s - node.status_s <= self._silence_s else Link.LOST

    def entries(self, now_s: float) -> tuple[DroneEntry, ...]:
        """Every drone ever seen, by name."""
        out = []
        for name in sorted(self._nodes):
            node = self._nodes[name]
            age = None if node.status_s == -math.inf else max(0.0, now_s - node.status_s)
            out.append(DroneEntry(name, node.info, node.status, self.link(name, now_s), age))
        return tuple(out)
