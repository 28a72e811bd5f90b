"""Stop wins, as a property: three browsers send random sequences of valid and invalid
messages to the real server on loopback (real WebSockets, FakeClock, real `Flight`), and
after every step the server answers, the command flown is in range, and a model of what
may fly judges the command the drone was sent at every 10 ms tick:

- after a Stop, Land or Emergency from anyone, until a Go or a Take off that the server
  accepted, the autopilot flies nothing: only pads with a stroke started after the stop
  may move the drone (a new stroke is manual flight, and allowed);
- a pad with no open stroke never moves the drone while the autopilot flies nothing (in
  MANUAL or stopped): a stroke is open from its `start` until its `end`, a stop, or
  300 ms without a refresh, and a `move` never opens one;
- nothing raises: no error is logged, and every client still gets its pong.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
from dataclasses import dataclass, field
from typing import Any

from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from stop_rig import StopRig, stop_rig

from sketchpilot.command import AXES, Command
from sketchpilot.sketch import Pad

DEAD_MAN_S = 0.3
PADS = [p.value for p in Pad]
POINT = st.lists(st.floats(0.0, 1.0), min_size=2, max_size=2)
BOX = st.lists(st.floats(-400.0, 500.0), min_size=4, max_size=4)


def _messages() -> st.SearchStrategy[dict[str, Any] | str]:
    stroke = st.builds(
        lambda pad, phase, a, b: {"type": "stroke", "pad": pad, "phase": phase, "points": [a, b]},
        st.sampled_from(PADS),
        st.sampled_from(["start", "move", "move", "end"]),
        POINT,
        POINT,
    )
    button = st.builds(
        lambda action: {"type": "button", "action": action},
        st.sampled_from(["takeoff", "land", "stop", "stop", "go", "go", "emergency", "reset"]),
    )
    target = st.builds(lambda box: {"type": "target", "box_px": box}, BOX)
    axis = st.sampled_from([0.0, 0.0, 0.5, -1.0])
    stick = st.builds(
        lambda r, p, v, y: {"type": "stick", "roll": r, "pitch": p, "vz": v, "yaw_rate": y},
        axis,
        axis,
        axis,
        axis,
    )
    other = st.sampled_from(
        [
            {"type": "settings", "speed_limit": 0.9},
            {"type": "settings", "speed_limit": 0.1},
            {"type": "orbit", "action": "start"},
            {"type": "orbit", "action": "stop"},
            '{"type": "ping", "t_ms": NaN}',
            '{"type": "ping", "t_ms": 1' + "0" * 320 + "}",
            '{"type": "stroke", "pad": "yaw", "phase": "move", "points": [[0, 0], [1e9, 0]]}',
            "{not json",
            '{"type": "fly_to_the_moon"}',
        ]
    )
    return st.one_of(stroke, stroke, button, target, stick, other)


STEP = st.one_of(
    st.tuples(st.integers(0, 2), _messages()),
    st.tuples(st.just(-1), st.sampled_from([0.02, 0.1, 0.25, 0.4])),
)


@dataclass
class Model:
    """What may fly: the stop latch and the open strokes, per (client, pad)."""

    stopped: bool = False
    open_s: dict[tuple[int, str], float] = field(default_factory=dict)

    def expire(self, now_s: float) -> None:
        for key, last_s in list(self.open_s.items()):
            if now_s - last_s > DEAD_MAN_S:
                del self.open_s[key]

    def pads_that_may_fly(self, now_s: float) -> set[str]:
        return {pad for (_, pad), last_s in self.open_s.items() if now_s - last_s <= DEAD_MAN_S}

    def sent(
        self,
        client: int,
        message: dict[str, Any] | str,
        refused: bool,
        now_s: float,
        hub_stopped: bool = False,
    ) -> None:
        """The server handled `message` from `client` (refused: it answered an error;
        hub_stopped: whether the server is stopped after it)."""
        self.expire(now_s)
        if not isinstance(message, dict):
            return
        kind = message.get("type")
        if kind == "stroke":
            key = (client, message["pad"])
            if message["phase"] == "start":
                self.open_s[key] = now_s  # a superset: the server may refuse it (busy)
            elif message["phase"] == "move" and key in self.open_s:
                self.open_s[key] = now_s
            elif message["phase"] == "end":
                self.open_s.pop(key, None)
        elif kind == "stick":
            for pad in Pad:
                if any(message[a] != 0 for a in pad.axes):
                    self.open_s[(client, pad.value)] = now_s
        elif kind == "button":
            action = message["action"]
            if action in ("stop", "land", "emergency"):
                self.stopped = True
                self.open_s.clear()
            elif action in ("go", "takeoff") and not refused:
                # Refusals are told once a second at most (a second refused take-off in a
                # row gets no event): so a go or take-off ends the stop only when the
                # server says it did. Stop, land and emergency always latch it above.
                self.stopped = hub_stopped


def _check(command: Command, may_fly: set[str], autopilot_may_fly: bool) -> None:
    values = command.as_tuple()
    assert all(math.isfinite(v) and -1.0 <= v <= 1.0 for v in values), command
    if autopilot_may_fly:
        return
    for axis, value in zip(AXES, values, strict=True):
        if value != 0.0:
            owners = {p.value for p in Pad if axis in p.axes}
            assert owners & may_fly, f"{axis}={value} with no open stroke on {owners}"


class _Errors(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.ERROR)
        self.records: list[logging.LogRecord] = []

    def emit(self, record: logging.LogRecord) -> None:
        self.records.append(record)


async def _answered(ws: Any) -> bool:
    """Wait for the pong to a ping sent now; True when an error event came before it."""
    await ws.send_json({"type": "ping", "t_ms": 3.0})
    refused = False
    while True:
        msg = json.loads((await asyncio.wait_for(ws.receive(), timeout=5)).data)
        if msg["type"] == "event" and msg["level"] in ("error", "warning"):
            refused = refused or msg["code"] in ("pilot_busy", "rejected", "failed")
        if msg["type"] == "pong" and msg["t_ms"] == 3.0:
            return refused


async def _scenario(steps: list[tuple[int, Any]]) -> None:
    model = Model()
    async with stop_rig() as r:
        sockets = [await r.ws() for _ in range(3)]
        for who, what in steps:
            start_s = r.clock.now_s()
            if who < 0:
                await r.fly(what)
            else:
                text = what if isinstance(what, str) else json.dumps(what)
                await sockets[who].send_str(text)
                refused = await _answered(sockets[who])
                model.sent(who, what, refused, r.clock.now_s(), r.hub.state().stopped)
                await r.fly(0.01)
            _judge(r, model, start_s)
        for ws in sockets:
            await _answered(ws)


def _judge(r: StopRig, model: Model, since_s: float) -> None:
    autonomous = r.hub.state().mode != "MANUAL"
    for t, command in r.flown:
        if t > since_s:
            _check(command, model.pads_that_may_fly(t), autonomous and not model.stopped)
    assert r.hub.state().stopped == model.stopped


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.lists(STEP, min_size=4, max_size=30))
# Found by CI: a second refused take-off within a second gets no event of its own.
@example(
    [
        (0, {"type": "stroke", "pad": "translate", "phase": "start", "points": [[0.0, 0.0]] * 2}),
        (0, {"type": "button", "action": "land"}),
        (1, {"type": "button", "action": "takeoff"}),
        (1, {"type": "button", "action": "takeoff"}),
    ]
)
def test_stop_wins_and_only_open_strokes_fly_whatever_three_clients_send(
    steps: list[tuple[int, Any]],
) -> None:
    errors = _Errors()
    logging.getLogger().addHandler(errors)
    try:
        asyncio.run(_scenario(steps))
    finally:
        logging.getLogger().removeHandler(errors)
    assert not errors.records, [rec.getMessage() for rec in errors.records]
