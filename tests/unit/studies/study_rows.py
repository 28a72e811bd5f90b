"""Hand-made results rows for the studies' tests."""

from __future__ import annotations

import dataclasses

from sketchpilot.studies.results import ResultRow


def row(participant: str, condition: str, **changes: object) -> ResultRow:
    base = ResultRow(
        study="study2", participant=participant, condition=condition, position=1,
        pilot="person", seed=None, targets_total=3, targets_reached=3, completed=True,
        time_s=60.0, crashes=0, images=0, coverage=0.0,
    )  # fmt: skip
    return dataclasses.replace(base, **changes)  # type: ignore[arg-type]
