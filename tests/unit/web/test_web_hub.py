"""The hub's pure parts: the message budget, parameters, and collection names."""

from __future__ import annotations

import time

import pytest

from sketchpilot.dataset.store import check_collection_name
from sketchpilot.web.controls import collection_name
from sketchpilot.web.session import HubParams, TokenBucket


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
