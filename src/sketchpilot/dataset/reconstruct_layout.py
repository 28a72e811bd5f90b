"""What a reconstruction writes where, and how it can match photos: the names the page,
the gallery and `dataset stats` need, importable without loading COLMAP.

Layout of ``DIR/reconstruction/`` (written by `reconstruct`, replaced as a whole):
``report.json`` (which photos registered, the metric fit), ``transforms.json``
(nerfstudio's camera layout), ``points.ply`` and ``preview.png``, beside the COLMAP
model itself.
"""

from __future__ import annotations

import enum
import json
from pathlib import Path

RECONSTRUCTION_DIR = "reconstruction"
REPORT_FILE = "report.json"
TRANSFORMS_FILE = "transforms.json"
POINTS_FILE = "points.ply"
PREVIEW_FILE = "preview.png"


class Matcher(enum.Enum):
    """Which photo pairs are matched: every pair, or each with its next few."""

    EXHAUSTIVE = "exhaustive"
    SEQUENTIAL = "sequential"


def read_registration(reconstruction: Path) -> dict[int, bool] | None:
    """Which sample indices registered, from a reconstruction folder's report.json, or
    None when there is no readable report."""
    try:
        value = json.loads((reconstruction / REPORT_FILE).read_text())
        return {int(p["index"]): bool(p["registered"]) for p in value["photos"]}
    except (OSError, ValueError, KeyError, TypeError):
        return None
