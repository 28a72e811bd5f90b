"""Shared test fixtures: small typed fakes, never mocks."""

from __future__ import annotations

import os

import pytest

from sketchpilot.clock import FakeClock


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    if os.environ.get("SKETCHPILOT_HARDWARE") == "1":
        return
    skip = pytest.mark.skip(reason="needs a real drone: set SKETCHPILOT_HARDWARE=1")
    for item in items:
        if "hardware" in item.keywords:
            item.add_marker(skip)


@pytest.fixture
def fake_clock() -> FakeClock:
    return FakeClock()
