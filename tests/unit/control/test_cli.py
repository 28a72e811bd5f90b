"""`sketchpilot collect`: bad input is refused with a one-line message and exit status 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from sketchpilot.cli import main


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--target", "unicorn"], "no object 'unicorn'"),
        (["--target", "ball", "--seconds", "0"], "1 to 3600 seconds"),
        (["--target", "ball", "--seconds", "nan"], "must be a number"),
        (["--target", "ball", "--speed", "90"], "orbit speed_deg_s"),
        (["--target", "ball", "--distance", "0.1"], "0.5 to 5 m"),
        (["--target", "ball", "--rate", "50"], "--rate"),
        (["--target", "ball", "--angle", "-5"], "angle_deg"),
        (["--target", "ball", "--label", "  "], "--label"),
        (["--target", "ball", "--label", "two\nlines"], "one line, 1-100 characters"),
        (["--target", "ball", "--label", "x" * 101], "one line, 1-100 characters"),
        (["--target", "ball", "--seed", "-1"], "--seed must not be negative"),
    ],
)
def test_bad_collect_options_are_refused_before_anything_flies(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    status = main(["collect", "--out", str(tmp_path / "set"), *extra])
    assert status == 2
    err = capsys.readouterr().err
    assert message in err
    assert err.count("\n") == 1
    assert not (tmp_path / "set").exists()


def test_a_collection_folder_with_a_bad_name_or_old_images_is_refused(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["collect", "--target", "ball", "--out", str(tmp_path / "a b")]) == 2
    assert "--out" in capsys.readouterr().err
    used = tmp_path / "used"
    used.mkdir()
    (used / "samples.jsonl").write_text("{}\n")
    assert main(["collect", "--target", "ball", "--out", str(used)]) == 2
    assert "not empty" in capsys.readouterr().err
    a_file = tmp_path / "server.log"
    a_file.write_text("not a folder\n")
    assert main(["collect", "--target", "ball", "--out", str(a_file)]) == 2
    assert "is a file, not a folder" in capsys.readouterr().err


def test_only_the_simulator_can_fly_a_scripted_collection(
    capsys: pytest.CaptureFixture[str],
) -> None:
    with pytest.raises(SystemExit) as exit_info:
        main(["collect", "--drone", "tello", "--target", "ball", "--out", "x"])
    assert exit_info.value.code == 2
    assert "invalid choice" in capsys.readouterr().err
