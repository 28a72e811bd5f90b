from __future__ import annotations

import json
import zipfile
from pathlib import Path

import pytest

from sketchpilot.cli import main


def test_dataset_stats_prints_json(
    collection_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["dataset", "stats", str(collection_dir), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["images"] == 12
    assert out["mean_psr"] == pytest.approx(sum(10.0 + i for i in range(12)) / 12)
    assert out["coverage"] == pytest.approx(12 / 36)
    assert out["labels"] == ["alarm", "ball"]


def test_dataset_stats_prints_a_summary_for_people(
    collection_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["dataset", "stats", str(collection_dir)]) == 0
    out = capsys.readouterr().out
    assert "images:    12" in out and "33% (12 of 36 bins, from ground truth)" in out


def test_dataset_export_writes_coco_and_yolo(
    collection_dir: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["dataset", "export", str(collection_dir), "--format", "coco"]) == 0
    assert len(json.loads((collection_dir / "annotations.json").read_text())["images"]) == 12
    assert main(["dataset", "export", str(collection_dir), "--format", "yolo"]) == 0
    assert len(list((collection_dir / "labels").glob("*.txt"))) == 12
    assert "12 images" in capsys.readouterr().out


def test_dataset_zip_writes_a_zip(collection_dir: Path, tmp_path: Path) -> None:
    out = tmp_path / "ball.zip"
    assert main(["dataset", "zip", str(collection_dir), "--out", str(out)]) == 0
    with zipfile.ZipFile(out) as archive:
        assert len(archive.namelist()) == 14


def test_dataset_commands_refuse_a_folder_that_is_not_a_collection(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["dataset", "stats", str(tmp_path)]) == 2
    assert "not a sketchpilot collection" in capsys.readouterr().err
    assert main(["dataset", "export", str(tmp_path / "missing"), "--format", "coco"]) == 2
    assert "is not a folder" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["dataset", "export", str(tmp_path), "--format", "voc"])
    assert exc.value.code == 2
