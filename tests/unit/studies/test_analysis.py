from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
from study_rows import row

from sketchpilot.studies.analysis import analyze, format_analysis, treatment_of
from sketchpilot.studies.figures import write_figures
from sketchpilot.studies.results import ResultRow
from sketchpilot.studies.study import load_study


def _pairs() -> list[ResultRow]:
    sui = [10.0, 12.0, 9.0, 11.0]
    joystick = [15.0, 14.0, 16.0, 13.0]
    rows = []
    for i, (a, b) in enumerate(zip(sui, joystick, strict=True)):
        p = f"P{i + 1}"
        rows.append(row(p, "sui", time_s=a, difficulty=2 + i % 2, targets_reached=3))
        rows.append(
            row(p, "joystick", time_s=b, difficulty=5 + i % 2, targets_reached=i % 2, position=2)
        )
    return rows


def test_the_paired_one_tailed_t_test_matches_the_hand_computed_statistic() -> None:
    analysis = analyze(load_study("study2"), _pairs())
    assert (analysis.treatment, analysis.control) == ("sui", "joystick")
    time = next(t for t in analysis.tests if t.measure == "time_s")
    # Differences -5, -2, -7, -2: mean -4, sd sqrt(6), t = -4 / (sqrt(6) / sqrt(4)).
    assert time.pairs == 4 and time.alternative == "less"
    assert time.t == pytest.approx(-4.0 / (math.sqrt(6.0) / 2.0))
    # A t table for 3 degrees of freedom: t(0.025) = 3.182, t(0.02) = 3.482.
    assert time.p is not None and 0.02 < time.p < 0.025
    targets = next(t for t in analysis.tests if t.measure == "targets_reached_pct")
    assert targets.alternative == "greater" and targets.p is not None and targets.p < 0.01
    crashes = next(t for t in analysis.tests if t.measure == "crashes")
    assert crashes.p is None and crashes.why == "no variation in the pairs"


def test_means_sds_and_the_papers_overall_targets_reached() -> None:
    analysis = analyze(load_study("study2"), _pairs())
    sui, joystick = analysis.conditions["sui"], analysis.conditions["joystick"]
    assert sui["time_s"].mean == pytest.approx(10.5) and joystick["time_s"].mean == 14.5
    assert sui["time_s"].sd == pytest.approx(math.sqrt(5.0 / 3.0))
    assert sui["difficulty"].mean == 2.5 and joystick["difficulty"].mean == 5.5
    # Across all participants: 2 of 12 targets with the joystick (the paper's 40% measure).
    assert analysis.targets_reached_pct == {"sui": 100.0, "joystick": pytest.approx(100 / 6)}
    assert analysis.participants == 4
    text = format_analysis(analysis)
    assert "time (s)" in text and "p = " in text


def test_a_repeated_run_counts_once_and_unpaired_participants_are_left_out_of_tests() -> None:
    rows = _pairs()
    rows.append(dataclasses.replace(rows[0], time_s=100.0))  # P1 flew sui again: the last counts
    rows.append(row("P9", "sui", time_s=1.0))  # no joystick run: not paired
    analysis = analyze(load_study("study2"), rows)
    time = next(t for t in analysis.tests if t.measure == "time_s")
    assert time.pairs == 4 and analysis.participants == 5
    assert analysis.conditions["sui"]["time_s"].n == 5


def test_the_treatment_is_the_condition_with_the_selection() -> None:
    assert treatment_of(load_study("study1")) == ("strokes+box", "strokes")
    assert treatment_of(load_study("study2")) == ("sui", "joystick")


def test_the_figures_are_drawn_as_pngs(tmp_path: Path) -> None:
    analysis = analyze(load_study("study2"), _pairs())
    paths = write_figures(analysis, _pairs(), tmp_path, tmp_path / "figures")
    assert [p.name for p in paths] == [
        "time_per_participant.png", "ratings.png", "flight_paths.png",
    ]  # fmt: skip
    for path in paths:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5_000
