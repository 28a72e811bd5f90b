from __future__ import annotations

import io
import json
import zipfile
from pathlib import Path

import cv2
import numpy as np
from pycocotools.coco import COCO

from sketchpilot.dataset.archive import write_zip
from sketchpilot.dataset.coco import write_coco
from sketchpilot.dataset.store import read_collection
from sketchpilot.dataset.yolo import write_yolo


def test_coco_export_loads_in_pycocotools_with_one_box_per_image(collection_dir: Path) -> None:
    collection = read_collection(collection_dir)
    path = write_coco(collection)
    assert path == collection_dir / "annotations.json"
    coco = COCO(str(path))
    assert sorted(coco.getImgIds()) == list(range(1, 13))
    names = {c["name"]: c["id"] for c in coco.loadCats(coco.getCatIds())}
    assert sorted(names) == ["alarm", "ball"]
    for sample in collection.samples:
        (image,) = coco.loadImgs(sample.index)
        assert (collection_dir / image["file_name"]).is_file()
        assert (image["width"], image["height"]) == (sample.width_px, sample.height_px)
        (ann,) = coco.loadAnns(coco.getAnnIds(imgIds=sample.index))
        assert ann["bbox"] == sample.box_px.as_list()
        assert ann["category_id"] == names[sample.label]
        assert ann["area"] == sample.box_px.w * sample.box_px.h
    assert len(coco.getImgIds(catIds=[names["alarm"]])) == 4


def test_yolo_export_parses_back_to_the_boxes(collection_dir: Path) -> None:
    collection = read_collection(collection_dir)
    write_yolo(collection)
    classes = (collection_dir / "classes.txt").read_text().splitlines()
    assert classes == ["alarm", "ball"]
    for sample in collection.samples:
        text = (collection_dir / "labels" / f"{sample.index:06d}.txt").read_text()
        (line,) = text.splitlines()
        cls, cx, cy, w, h = line.split()
        assert classes[int(cls)] == sample.label
        values = np.array([float(cx), float(cy), float(w), float(h)])
        assert np.all((values >= 0) & (values <= 1))
        x0 = (values[0] - values[2] / 2) * sample.width_px
        y0 = (values[1] - values[3] / 2) * sample.height_px
        back = [x0, y0, values[2] * sample.width_px, values[3] * sample.height_px]
        assert np.allclose(back, sample.box_px.as_list(), atol=1e-3)
    yaml = (collection_dir / "data.yaml").read_text()
    assert 'names:\n  0: "alarm"\n  1: "ball"\n' in yaml


def test_zip_holds_a_snapshot_with_its_images_samples_and_coco(collection_dir: Path) -> None:
    buffer = io.BytesIO()
    assert write_zip(collection_dir, buffer) == 12
    with zipfile.ZipFile(buffer) as archive:
        assert archive.testzip() is None
        names = set(archive.namelist())
        assert "ball-1/samples.jsonl" in names and "ball-1/annotations.json" in names
        assert sum(n.startswith("ball-1/images/") for n in names) == 12
        data = archive.read("ball-1/images/000003.jpg")
        image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
        assert image.shape == (120, 160, 3)
        coco = json.loads(archive.read("ball-1/annotations.json"))
        assert len(coco["annotations"]) == 12
        manifest = archive.read("ball-1/samples.jsonl")
    assert manifest == (collection_dir / "samples.jsonl").read_bytes()
