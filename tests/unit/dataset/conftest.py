"""Fixtures for the dataset tests."""

from __future__ import annotations

from pathlib import Path

import pytest
from dataset_fakes import fill_collection


@pytest.fixture
def collection_dir(tmp_path: Path) -> Path:
    fill_collection(tmp_path, "ball-1", 12, label=lambda i: "ball" if i % 3 else "alarm")
    return tmp_path / "ball-1"
