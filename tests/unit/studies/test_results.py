from __future__ import annotations

import csv
import itertools
from pathlib import Path

import pytest
from study_rows import row

from sketchpilot.studies.results import (
    ResultsFile,
    condition_order,
    latin_square,
    next_condition,
)
from sketchpilot.studies.study import StudyError, load_study


def test_rows_round_trip_through_a_csv_that_a_standard_reader_opens(tmp_path: Path) -> None:
    results = ResultsFile.of(tmp_path, "study2")
    first = row("P01", "sui", difficulty=2, tlx_mental=35.0)
    second = row("P01", "joystick", position=2, time_s=180.0, completed=False, crashes=1)
    results.append(first)
    results.append(second)
    assert results.path == tmp_path / "studies" / "study2" / "results.csv"
    assert results.read() == [first, second]
    with open(results.path, newline="") as f:
        table = list(csv.DictReader(f))
    assert [r["condition"] for r in table] == ["sui", "joystick"]
    assert table[0]["difficulty"] == "2" and table[1]["difficulty"] == ""
    assert table[1]["time_s"] == "180.0"


def test_a_torn_last_line_is_skipped_and_counted_and_the_rest_kept(tmp_path: Path) -> None:
    results = ResultsFile.of(tmp_path, "study2")
    results.append(row("P01", "sui"))
    with open(results.path, "a") as f:
        f.write("study2,P02,joys")  # the machine died mid-write
    assert [r.participant for r in results.read()] == ["P01"]
    assert results.skipped == 1


def test_bad_rows_are_refused_with_the_field_named() -> None:
    with pytest.raises(ValueError, match="participant ID"):
        row("../etc", "sui")
    with pytest.raises(ValueError, match="difficulty rating"):
        row("P1", "sui", difficulty=8)
    with pytest.raises(ValueError, match="NASA-TLX"):
        row("P1", "sui", tlx_effort=101.0)
    with pytest.raises(ValueError, match="time_s"):
        row("P1", "sui", time_s=float("nan"))


def test_balanced_latin_squares_put_each_condition_in_each_position_and_after_each_other() -> None:
    for n in (2, 3, 4, 5):
        square = latin_square(n)
        assert len(square) == (n if n % 2 == 0 else 2 * n)
        for position in range(n):
            counts = [sum(r[position] == c for r in square) for c in range(n)]
            assert len(set(counts)) == 1
        follows = {(a, b): 0 for a in range(n) for b in range(n) if a != b}
        for r in square:
            for a, b in itertools.pairwise(r):
                follows[(a, b)] += 1
        assert len(set(follows.values())) == 1


def test_participants_alternate_orders_and_keep_theirs_when_they_come_back(tmp_path: Path) -> None:
    study = load_study("study2")
    results = ResultsFile.of(tmp_path, "study2")
    assert condition_order(study, results, "P01") == ("sui", "joystick")
    assert next_condition(study, results, "P01") == ("sui", 1)
    results.append(row("P01", "sui"))
    assert next_condition(study, results, "P01") == ("joystick", 2)
    assert condition_order(study, results, "P02") == ("joystick", "sui")
    results.append(row("P02", "joystick"))
    results.append(row("P01", "joystick", position=2))
    with pytest.raises(StudyError, match="every condition"):
        next_condition(study, results, "P01")
    assert next_condition(study, results, "P02") == ("sui", 2)
    assert condition_order(study, results, "P03") == ("sui", "joystick")
