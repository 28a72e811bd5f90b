"""The ground station's safety presses: waiting for the node's announcement."""

from __future__ import annotations

import asyncio
import json

from sketchpilot.fleet.ground import _announced


def test_a_press_counts_as_announced_only_on_its_own_event() -> None:
    async def scenario() -> tuple[bool, bool]:
        inbox: asyncio.Queue[str] = asyncio.Queue()
        inbox.put_nowait(json.dumps({"type": "state", "drone_state": "flying"}))
        inbox.put_nowait(json.dumps({"type": "event", "code": "land"}))
        # Another button's event is not this one's: not announced, within the time.
        other = await _announced(inbox, "stop", 0.05)
        inbox.put_nowait(json.dumps({"type": "event", "code": "stop"}))
        return other, await _announced(inbox, "stop", 0.05)

    other, stop = asyncio.run(scenario())
    assert not other and stop
