from __future__ import annotations

from pathlib import Path

import pytest

# Real AR.Drone captures (provenance and expected values in their SOURCE.md) are read
# from the shared folder beside the project, not copied into it.
FIXTURES = Path(__file__).resolve().parents[4].parent / "shared" / "fixtures" / "ardrone"
if not FIXTURES.is_dir():
    pytest.skip(f"the AR.Drone captures are not at {FIXTURES}", allow_module_level=True)


@pytest.fixture
def navdata_bin() -> bytes:
    return (FIXTURES / "navdata.bin").read_bytes()
