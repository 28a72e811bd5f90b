"""COCO export: ``annotations.json`` beside ``images/``.

One COCO image per sample, one bounding-box annotation per image, one category per
distinct label (ids 1, 2, ... in label order). ``file_name`` is the image's path relative
to the collection folder (``images/000001.jpg``), so the folder is the image root. The
format is the object-detection one of https://cocodataset.org/#format-data.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .store import Collection, write_atomic

COCO_FILE = "annotations.json"


def coco_json(collection: Collection) -> bytes:
    """The COCO document of a collection, as UTF-8 JSON bytes."""
    category_ids = {label: i for i, label in enumerate(collection.labels, start=1)}
    images: list[dict[str, Any]] = []
    annotations: list[dict[str, Any]] = []
    for sample in collection.samples:
        images.append(
            {
                "id": sample.index,
                "file_name": sample.image_file,
                "width": sample.width_px,
                "height": sample.height_px,
                # Not COCO fields; COCO readers ignore them.
                "capture_time_s": sample.capture_time_s,
                "frame_id": sample.frame_id,
            }
        )
        box = sample.box_px
        annotations.append(
            {
                "id": sample.index,
                "image_id": sample.index,
                "category_id": category_ids[sample.label],
                "bbox": [box.x, box.y, box.w, box.h],
                "area": box.area,
                "iscrowd": 0,
                "psr": sample.psr,
            }
        )
    document = {
        "info": {
            "description": f"sketchpilot collection {collection.directory.name}",
            "version": "1",
        },
        "licenses": [],
        "images": images,
        "annotations": annotations,
        "categories": [
            {"id": i, "name": label, "supercategory": "object"} for label, i in category_ids.items()
        ],
    }
    return json.dumps(document, indent=1, allow_nan=False).encode()


def write_coco(collection: Collection, path: Path | None = None) -> Path:
    """Write the COCO file (by default the collection's annotations.json); returns its path.

    Raises:
        CollectionError: the file cannot be written.
    """
    target = collection.directory / COCO_FILE if path is None else Path(path)
    write_atomic(target, coco_json(collection))
    return target
