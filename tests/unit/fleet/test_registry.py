from __future__ import annotations

import json

import pytest

from sketchpilot.fleet.info import NodeInfo
from sketchpilot.fleet.registry import FleetRegistry, Link, NodeStatus

INFO = NodeInfo("d1", "sim", 320, 180, 15.0, 80.0, "0.1.0")
STATE = json.dumps(
    {"drone_state": "flying", "battery_pct": 77.0, "mode": "TRACKING", "pilot": {"name": "Ada"}}
)


def test_a_token_adds_a_drone_that_is_connecting_until_its_state_comes() -> None:
    registry = FleetRegistry(silence_s=2.0)
    assert registry.token("d1", True) is True
    assert registry.link("d1", 0.0) is Link.CONNECTING
    registry.info(INFO)
    registry.status("d1", NodeStatus.from_state(STATE), 1.0)
    (entry,) = registry.entries(1.5)
    assert entry.link is Link.OK
    assert entry.to_json() == {
        "name": "d1",
        "kind": "sim",
        "camera_width_px": 320,
        "camera_height_px": 180,
        "drone_state": "flying",
        "battery_pct": 77.0,
        "mode": "TRACKING",
        "pilot": "Ada",
        "link": "ok",
    }


def test_silence_longer_than_the_limit_is_a_lost_link() -> None:
    registry = FleetRegistry(silence_s=2.0)
    registry.token("d1", True)
    registry.status("d1", NodeStatus.from_state(STATE), 10.0)
    assert registry.link("d1", 12.0) is Link.OK
    assert registry.link("d1", 12.01) is Link.LOST


def test_a_token_that_goes_is_a_lost_link_for_that_drone_alone() -> None:
    registry = FleetRegistry()
    for name in ("d1", "d2"):
        registry.token(name, True)
        registry.status(name, NodeStatus.from_state(STATE), 0.0)
    registry.token("d1", False)
    links = {e.name: e.link for e in registry.entries(0.1)}
    assert links == {"d1": Link.LOST, "d2": Link.OK}
    # It comes back: connecting, then ok with its first state.
    assert registry.token("d1", True) is False
    assert registry.link("d1", 0.2) is Link.CONNECTING
    registry.status("d1", NodeStatus.from_state(STATE), 0.3)
    assert registry.link("d1", 0.3) is Link.OK


def test_a_state_before_the_token_adds_the_drone() -> None:
    registry = FleetRegistry()
    assert registry.status("d3", NodeStatus.from_state(STATE), 0.0) is True
    assert "d3" in registry and registry.link("d3", 0.0) is Link.OK


@pytest.mark.parametrize(
    "text",
    [
        "not json",
        "[1]",
        json.dumps({"drone_state": 3}),
        json.dumps({"drone_state": "x", "battery_pct": "9"}),
    ],
)
def test_bad_state_texts_are_refused(text: str) -> None:
    with pytest.raises(ValueError):
        NodeStatus.from_state(text)


def test_bad_names_are_refused() -> None:
    with pytest.raises(ValueError):
        FleetRegistry().token("no/slashes", True)


def test_node_info_round_trips_and_refuses_junk() -> None:
    assert NodeInfo.from_json(INFO.to_json()) == INFO
    assert json.loads(INFO.to_json())["topic_prefix"] == "/d1"
    for text in ("{}", "[]", "nope", json.dumps({**json.loads(INFO.to_json()), "kind": "blimp"})):
        with pytest.raises(ValueError):
            NodeInfo.from_json(text)
