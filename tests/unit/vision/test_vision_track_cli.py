"""`sketchpilot track` on a small generated sequence: JSON lines out, clear errors in."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from sketchpilot.cli import main
from sketchpilot.geometry import BoxPx
from sketchpilot.vision.synthetic import SyntheticParams, SyntheticScene

N_FRAMES = 12


def write_sequence(folder: Path, suffix: str = ".png") -> list[BoxPx]:
    params = SyntheticParams(
        width_px=240, height_px=160, n_frames=N_FRAMES, radius_px=16, path_px=(30, 15)
    )
    scene = SyntheticScene(params, np.random.default_rng(11))
    folder.mkdir(exist_ok=True)
    for k in range(N_FRAMES):
        # Names sort in frame order; a stray text file must be ignored.
        assert cv2.imwrite(str(folder / f"frame_{k:04d}{suffix}"), scene.frame(k))
    (folder / "notes.txt").write_text("not an image")
    return [scene.box(k) for k in range(N_FRAMES)]


def box_arg(box: BoxPx) -> str:
    return ",".join(f"{v:.2f}" for v in box.as_list())


def run_track(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, list[str], str]:
    status = main(["track", *args])
    out, err = capsys.readouterr()
    return status, out.splitlines(), err


@pytest.mark.parametrize("tracker", ["default", "filter", "paper"])
def test_track_prints_one_json_line_per_frame_with_the_documented_fields(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], tracker: str
) -> None:
    truth = write_sequence(tmp_path / "seq")
    status, lines, err = run_track(
        ["--frames", str(tmp_path / "seq"), "--box", box_arg(truth[0]), "--tracker", tracker],
        capsys,
    )
    assert status == 0, err
    assert len(lines) == N_FRAMES
    records = [json.loads(line) for line in lines]
    for k, record in enumerate(records):
        assert set(record) == {"frame", "box", "psr", "ok", "held", "ms"}
        assert record["frame"] == k + 1
        assert len(record["box"]) == 4
        assert isinstance(record["ok"], bool)
        assert isinstance(record["psr"], float)
        assert record["ms"] >= 0
    assert records[0]["box"] == pytest.approx(truth[0].as_list(), abs=0.01)
    if tracker in ("default", "filter"):
        for record, box in zip(records, truth, strict=True):
            assert record["ok"]
            assert BoxPx(*record["box"]).iou(box) > 0.6


def test_track_with_scale_reports_boxes_in_original_image_pixels(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    truth = write_sequence(tmp_path / "seq", ".jpg")
    args = ["--frames", str(tmp_path / "seq"), "--box", box_arg(truth[0])]
    status, full, _ = run_track(args, capsys)
    assert status == 0
    status, half, _ = run_track([*args, "--scale", "0.5"], capsys)
    assert status == 0
    last_full = BoxPx(*json.loads(full[-1])["box"])
    last_half = BoxPx(*json.loads(half[-1])["box"])
    assert json.loads(half[0])["box"] == pytest.approx(truth[0].as_list(), abs=0.01)
    assert last_half.iou(truth[-1]) > 0.5
    assert last_half.iou(last_full) > 0.6


@pytest.mark.parametrize(
    ("box", "message"),
    [
        ("1000,10,20,20", "outside the first image"),
        ("10,10,0,20", "above zero"),
        ("10,10,20,-3", "above zero"),
        ("10,10,20", "four numbers"),
        ("a,b,c,d", "four numbers"),
        ("10,nan,20,20", "finite"),
    ],
)
def test_track_rejects_a_bad_box_with_exit_status_2(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], box: str, message: str
) -> None:
    write_sequence(tmp_path / "seq")
    status, lines, err = run_track(["--frames", str(tmp_path / "seq"), "--box", box], capsys)
    assert status == 2
    assert lines == []
    assert message in err
    assert err.startswith("sketchpilot track: ")


def test_track_rejects_a_missing_or_empty_folder_and_a_bad_scale(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    status, _, err = run_track(["--frames", str(tmp_path / "nope"), "--box", "1,1,5,5"], capsys)
    assert (status, "no such folder" in err) == (2, True)
    (tmp_path / "empty").mkdir()
    (tmp_path / "empty" / "readme.txt").write_text("x")
    status, _, err = run_track(["--frames", str(tmp_path / "empty"), "--box", "1,1,5,5"], capsys)
    assert (status, "no .jpg, .jpeg or .png" in err) == (2, True)
    write_sequence(tmp_path / "seq")
    for scale in ("0", "-1", "nan", "9"):
        status, _, err = run_track(
            ["--frames", str(tmp_path / "seq"), "--box", "1,1,5,5", "--scale", scale], capsys
        )
        assert (status, "--scale" in err) == (2, True)
    status, _, err = run_track(
        ["--frames", str(tmp_path / "seq"), "--box", "1,1,5,5", "--seed", "-1"], capsys
    )
    assert (status, "--seed must not be negative" in err) == (2, True)


def test_track_rejects_an_unreadable_or_differently_sized_image(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    truth = write_sequence(tmp_path / "seq")
    (tmp_path / "seq" / "frame_0005.png").write_bytes(b"not a png")
    args = ["--frames", str(tmp_path / "seq"), "--box", box_arg(truth[0])]
    status, lines, err = run_track(args, capsys)
    assert status == 2
    assert len(lines) == 5  # frames before the bad one were reported
    assert "frame_0005.png" in err
    cv2.imwrite(str(tmp_path / "seq" / "frame_0005.png"), np.zeros((10, 10, 3), np.uint8))
    status, _, err = run_track(args, capsys)
    assert status == 2
    assert "10x10" in err


def test_the_installed_command_runs_track_end_to_end(tmp_path: Path) -> None:
    truth = write_sequence(tmp_path / "seq")
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "sketchpilot",
            "track",
            "--frames",
            str(tmp_path / "seq"),
            "--box",
            box_arg(truth[0]),
        ],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert len(done.stdout.splitlines()) == N_FRAMES
