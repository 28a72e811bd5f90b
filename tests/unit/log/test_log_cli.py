from __future__ import annotations

import json
from pathlib import Path

import pytest
from log_fakes import PATH_LENGTH_M, write_synthetic_flight

from sketchpilot.cli import main


def test_report_command_writes_the_report_and_prints_metrics(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    log = tmp_path / "flight.mcap"
    write_synthetic_flight(log)
    out = tmp_path / "report"
    assert main(["report", str(log), "--out", str(out), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed["distance_m"] == pytest.approx(PATH_LENGTH_M, rel=0.05)
    assert {p.name for p in out.iterdir()} == {"flight_path.png", "timeline.png", "metrics.json"}
    assert main(["report", str(log), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "target alarm: reached at" in text and "target ball: not reached" in text


def test_report_command_refuses_a_missing_or_foreign_file(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["report", str(tmp_path / "nope.mcap"), "--out", str(tmp_path)]) == 2
    assert "is not a file" in capsys.readouterr().err
    junk = tmp_path / "junk.mcap"
    junk.write_text("hello")
    assert main(["report", str(junk), "--out", str(tmp_path / "r")]) == 2
    assert "not an MCAP flight log" in capsys.readouterr().err


def test_report_command_repairs_a_log_cut_short(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    from mcap.reader import make_reader

    log = tmp_path / "flight.mcap"
    write_synthetic_flight(log)
    cut = tmp_path / "cut.mcap"
    data = log.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    fixed = tmp_path / "fixed.mcap"
    assert main(["report", str(cut), "--out", str(tmp_path / "r"), "--repair", str(fixed)]) == 0
    out = capsys.readouterr().out
    assert "cut short" in out and f"wrote {fixed}" in out
    with open(fixed, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert summary.statistics.message_count > 1000
