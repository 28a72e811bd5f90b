"""The hub's pure parts: the message budget, parameters, collection names, and the
dispatch table (on a fake clock, no sockets)."""

from __future__ import annotations

import asyncio
import json
import time

import pytest
from test_web_messages import CLIENT_MESSAGES

from sketchpilot.clock import FakeClock
from sketchpilot.dataset.store import check_collection_name
from sketchpilot.web.controls import collection_name
from sketchpilot.web.hub import Hub
from sketchpilot.web.messages import StickMsg, encode
from sketchpilot.web.session import HubParams, TokenBucket
from sketchpilot.web.video import MjpegBroadcaster
from web_fakes import FakeDrone, bare_station


def test_bucket_spends_its_burst_then_refills_at_its_rate() -> None:
    bucket = TokenBucket(rate_per_s=10.0, burst=3.0)
    assert [bucket.take(0.0) for _ in range(4)] == [True, True, True, False]
    assert not bucket.take(0.05)  # half a token
    assert bucket.take(0.1)
    assert not bucket.take(0.1)
    # A long pause refills up to the burst, no more.
    assert [bucket.take(100.0) for _ in range(4)] == [True, True, True, False]


def test_bucket_never_gains_from_time_going_backwards() -> None:
    bucket = TokenBucket(rate_per_s=10.0, burst=1.0)
    assert bucket.take(5.0)
    assert not bucket.take(4.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"state_rate_hz": 5.0},
        {"state_rate_hz": float("nan")},
        {"rate_per_s": 0.0},
        {"burst": 0.0},
        {"outbox": 2},
        {"flood_drops": 0},
        {"speed_limit": 1.2},
    ],
)
def test_bad_hub_parameters_are_refused(kwargs: dict[str, float]) -> None:
    with pytest.raises(ValueError):
        HubParams(**kwargs)  # type: ignore[arg-type]


def test_collection_names_are_safe_folder_names_from_the_label_and_time() -> None:
    when = time.strptime("2026-01-14 09:30:00", "%Y-%m-%d %H:%M:%S")
    assert collection_name("Soccer Ball!", when) == "soccer-ball-20260114-093000"
    assert collection_name("../../etc", when) == "etc-20260114-093000"
    assert collection_name("   ", when) == "object-20260114-093000"
    assert collection_name("Fußball Nº 5", when) == "fu-ball-n-5-20260114-093000"


@pytest.mark.parametrize("label", ["Soccer Ball!", "Fußball Nº 5", "a" * 300, "--", "x/y\\z"])
def test_collection_names_pass_the_dataset_stores_own_check(label: str) -> None:
    name = collection_name(label, time.localtime(0))
    assert check_collection_name(name) == name


def test_every_client_message_type_is_dispatched_to_a_handler() -> None:
    async def scenario() -> list[list[str]]:
        clock = FakeClock()
        drone = FakeDrone(clock)
        await drone.connect()
        hub = Hub(bare_station(drone, clock), MjpegBroadcaster(drone, clock))
        codes = []
        for message in [*CLIENT_MESSAGES, StickMsg(0.1, 0.0, 0.0, 0.0)]:
            session = hub.connect()
            session.outbox.clear()
            assert await hub.handle_text(session, encode(message))
            sent = [json.loads(text) for text in session.outbox]
            codes.append([m.get("code", m["type"]) for m in sent if m["type"] != "state"])
            hub.disconnect(session)
        return codes

    codes = asyncio.run(scenario())
    # Each got its handler's answer (a pong, a refusal for want of tracking, ...),
    # none the catch-all of a message nothing handles.
    assert all("internal_error" not in c and "invalid_message" not in c for c in codes), codes
    assert ["pong"] in codes and any("rejected" in c for c in codes)
