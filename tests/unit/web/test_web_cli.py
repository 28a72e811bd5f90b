"""`sketchpilot serve`: bad options are refused with one clear line and exit status 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from sketchpilot.cli import main
from sketchpilot.vision import factory


@pytest.mark.parametrize(
    ("argv", "reason"),
    [
        (["--port", "70000"], "--port must be 0-65535"),
        (["--token", "short"], "at least 8"),
        (["--token", "has spaces in it"], "must not contain spaces"),
        (["--speed-limit", "1.5"], "between 0 and 1"),
        (["--speed-limit", "nan"], "between 0 and 1"),
        (["--allow-origin", "evil.example"], "http://host:port"),
        (["--participant", "P01"], "go with --study NAME"),
        (["--study", "study2", "--condition", "sui"], "goes with --participant"),
    ],
)
def test_bad_serve_options_exit_2_with_a_reason(
    argv: list[str], reason: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["serve", *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith("sketchpilot serve: ") and reason in err
    assert "Traceback" not in err


def test_a_data_folder_that_cannot_be_one_is_refused_at_start_up(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Not at the first take-off, where the flight would go unlogged.
    a_file = tmp_path / "notes.txt"
    a_file.write_text("a file\n")
    for data in (a_file, a_file / "below"):
        assert main(["serve", "--port", "0", "--data", str(data)]) == 2
        err = capsys.readouterr().err
        assert err.startswith(f"sketchpilot serve: --data {data}: cannot keep photos")
        assert f"({a_file.resolve()} is a file)" in err and "Traceback" not in err
    # A fleet's drone node keeps its own photos and logs: the same check.
    assert main(["node", "--name", "drone1", "--data", str(a_file)]) == 2
    assert "--data" in capsys.readouterr().err


def test_serve_help_names_the_options_users_need(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        main(["serve", "--help"])
    assert done.value.code == 0
    text = capsys.readouterr().out
    for option in ("--drone", "--host", "--port", "--token", "--speed-limit", "--data"):
        assert option in text
    assert "--tracker {default,learned,filter,paper}" in text


@pytest.mark.parametrize(
    "argv",
    [
        ["serve", "--tracker", "learned"],
        ["track", "--frames", ".", "--box", "1,1,20,20", "--tracker", "learned"],
        ["collect", "--target", "ball", "--out", "never", "--tracker", "learned"],
    ],
)
def test_the_learned_tracker_without_onnx_runtime_is_refused_before_anything_starts(
    argv: list[str], capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(factory, "runtime_available", lambda: False)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"sketchpilot {argv[0]}: --tracker learned: ") and "ONNX Runtime" in err
    assert "Traceback" not in err
