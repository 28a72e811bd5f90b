"""A zip of a collection, for the page's download button.

The zip holds a consistent snapshot even while the collection grows: the samples read at
the start, their images, a ``samples.jsonl`` of exactly those samples and their COCO
``annotations.json``, all under one folder named after the collection. JPEGs are stored
as they are (compressing them again gains nothing).
"""

from __future__ import annotations

import zipfile
from pathlib import Path
from typing import IO

from sketchpilot.errors import CollectionError

from .coco import COCO_FILE, coco_json
from .store import SAMPLES_FILE, read_collection


def write_zip(directory: Path, out: Path | IO[bytes]) -> int:
    """Write the zip of the collection in `directory` to a path or a binary stream.

    Returns the number of images in it.

    Raises:
        CollectionError: not a collection, a listed image is missing, or the write failed.
    """
    collection = read_collection(directory)
    root = collection.directory.resolve().name
    try:
        with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_STORED) as archive:
            for sample in collection.samples:
                path = collection.image_path(sample)
                if not path.is_file():
                    raise CollectionError(f"{path} is listed in {SAMPLES_FILE} but missing")
                archive.write(path, f"{root}/{sample.image_file}")
            manifest = b"".join(s.to_json_line() for s in collection.samples)
            deflate = zipfile.ZIP_DEFLATED
            archive.writestr(f"{root}/{SAMPLES_FILE}", manifest, compress_type=deflate)
            archive.writestr(f"{root}/{COCO_FILE}", coco_json(collection), compress_type=deflate)
    except OSError as exc:
        raise CollectionError(f"cannot write the zip of {directory}: {exc}") from None
    return len(collection.samples)
