"""`sketchpilot emulate px4|ardupilot` as a user types it: bad options are one line."""

from __future__ import annotations

import pytest

from sketchpilot.cli import main


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["px4", "--out-port", "70000"], "--out-port must be in 1..65535"),
        (["ardupilot", "--local-port", "-1"], "local port must be in 0..65535"),
        (["px4", "--sim-seed", "-1"], "--sim-seed must not be negative"),
        (["px4", "--host", ""], "host must be an address"),
    ],
)
def test_bad_options_exit_with_status_2_and_one_line(
    args: list[str], message: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["emulate", *args]) == 2
    err = capsys.readouterr().err
    assert message in err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
