from __future__ import annotations

from pathlib import Path

import pytest

FIXTURES = Path(__file__).resolve().parents[3] / "fixtures" / "ardrone"


@pytest.fixture
def navdata_bin() -> bytes:
    return (FIXTURES / "navdata.bin").read_bytes()
