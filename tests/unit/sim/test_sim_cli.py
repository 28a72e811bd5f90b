"""`sketchpilot sim snapshot` and `sketchpilot sim demo`."""

from __future__ import annotations

import asyncio
import dataclasses
import io
import json
from pathlib import Path

import cv2
import pytest

from sketchpilot.cli import main
from sketchpilot.sim.cli import run_demo
from sketchpilot.sim.config import SimConfig


def test_snapshot_writes_a_png_and_prints_the_visible_objects_as_json(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "view.png"
    assert main(["sim", "snapshot", "--out", str(out)]) == 0
    image = cv2.imread(str(out))
    assert image is not None and image.shape == (360, 640, 3)
    report = json.loads(capsys.readouterr().out)
    names = {o["name"] for o in report["objects"]}
    assert "ball" in names  # the default pose faces the ball
    ball = next(o for o in report["objects"] if o["name"] == "ball")
    x, y, w, h = ball["box_px"]
    assert x >= 0 and y >= 0
    assert x + w <= 640 and y + h <= 360
    # Facing the ball: its box is near the middle column.
    assert abs(x + w / 2 - 320) < 20


def test_snapshot_from_a_given_pose_facing_away_lists_no_ball(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "back.png"
    args = ["sim", "snapshot", "--out", str(out), "--x", "0", "--y", "0", "--z", "1.5"]
    assert main([*args, "--yaw-deg", "180"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["pose"] == {"x_m": 0.0, "y_m": 0.0, "z_m": 1.5, "yaw_deg": 180.0}
    assert "ball" not in {o["name"] for o in report["objects"]}
    assert "door" in {o["name"] for o in report["objects"]}  # on the west wall


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--x", "12"], "outside the room"),
        (["--z", "nan"], "finite"),
        (["--z", "-1"], "pose z"),
        (["--x", "2.5", "--y", "0.6", "--z", "0.5"], "inside 'cabinet'"),
    ],
)
def test_snapshot_rejects_poses_outside_the_room_with_exit_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], extra: list[str], message: str
) -> None:
    assert main(["sim", "snapshot", "--out", str(tmp_path / "a.png"), *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert not (tmp_path / "a.png").exists()


def test_snapshot_rejects_an_unknown_image_type_or_missing_folder(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sim", "snapshot", "--out", str(tmp_path / "a.gif")]) == 2
    assert ".png" in capsys.readouterr().err
    assert main(["sim", "snapshot", "--out", str(tmp_path / "no" / "a.png")]) == 2
    assert "does not exist" in capsys.readouterr().err


@pytest.mark.slow
def test_the_demo_flies_to_the_ball_and_lands_safely_on_simulated_time() -> None:
    camera = dataclasses.replace(SimConfig().camera, width_px=160, height_px=90)
    out = io.StringIO()
    assert asyncio.run(run_demo(fast=True, out=out, config=SimConfig(camera=camera))) == 0
    text = out.getvalue()
    assert text.endswith("landed safely\n")
    for phase in ("take off", "turn", "approach", "hover", "land"):
        assert phase in text
    assert "state=flying" in text and "state=landed" in text
