"""The collected photos over HTTP, from collections written by the real dataset store."""

from __future__ import annotations

import asyncio
import io
import json
import zipfile
from pathlib import Path

import cv2
import numpy as np
import pytest
from aiohttp import web
from aiohttp.test_utils import TestClient, TestServer

from sketchpilot.dataset.store import CollectionWriter
from sketchpilot.geometry import BoxPx
from sketchpilot.web.auth import Auth
from sketchpilot.web.gallery import Gallery

TOKEN = "gallery-token-123456"
AUTH = {"Authorization": f"Bearer {TOKEN}"}


def _collect(root: Path, name: str, label: str, count: int) -> None:
    with CollectionWriter(root, name, jpeg_quality=90) as writer:
        for k in range(count):
            image = np.full((90, 160, 3), 40 * k % 256, np.uint8)
            writer.add(
                image,
                box_px=BoxPx(10, 10, 40, 30),
                psr=20.0 + k,
                capture_time_s=float(k),
                frame_id=k,
                label=label,
            )


def _get_all(root: Path, paths: list[str], headers: dict[str, str]) -> list[tuple[int, bytes]]:
    async def main() -> list[tuple[int, bytes]]:
        app = web.Application(middlewares=[Auth(TOKEN).middleware])
        Gallery(root).add_routes(app)
        async with TestClient(TestServer(app, host="127.0.0.1", port=0)) as client:
            out = []
            for path in paths:
                response = await client.get(path, headers=headers)
                out.append((response.status, await response.read()))
            return out

    return asyncio.run(main())


@pytest.fixture
def data_dir(tmp_path: Path) -> Path:
    _collect(tmp_path, "ball-1", "soccer ball", 3)
    _collect(tmp_path, "alarm", "fire alarm", 1)
    (tmp_path / "not-a-collection").mkdir()
    return tmp_path


def test_collections_are_listed_and_their_photos_served_as_jpeg(data_dir: Path) -> None:
    (listed, one, image) = _get_all(
        data_dir,
        ["/api/collections", "/api/collections/ball-1?limit=2", "/data/ball-1/images/000002.jpg"],
        AUTH,
    )
    assert listed[0] == 200
    names = {c["name"]: c for c in json.loads(listed[1])}
    assert set(names) == {"ball-1", "alarm"}
    assert names["ball-1"]["images"] == 3 and names["ball-1"]["labels"] == ["soccer ball"]
    assert one[0] == 200
    body = json.loads(one[1])
    assert body["images"] == 3 and [s["index"] for s in body["samples"]] == [3, 2]
    assert body["samples"][0]["image"] == "/data/ball-1/images/000003.jpg"
    assert body["samples"][0]["box_px"] == [10.0, 10.0, 40.0, 30.0]
    assert image[0] == 200
    decoded = cv2.imdecode(np.frombuffer(image[1], np.uint8), cv2.IMREAD_COLOR)
    assert decoded.shape == (90, 160, 3) and abs(int(decoded[45, 80, 0]) - 40) <= 3


def test_bad_names_never_reach_outside_the_data_folder(data_dir: Path) -> None:
    statuses = [
        status
        for status, _ in _get_all(
            data_dir,
            [
                "/api/collections/..",
                "/api/collections/.hidden",
                "/api/collections/nope",
                "/api/collections/not-a-collection",
                "/data/ball-1/images/..%2F..%2Fsamples.jsonl",
                "/data/ball-1/images/samples.jsonl",
                "/data/ball-1/images/000009.jpg",
                "/data/%2E%2E/images/000001.jpg",
                "/api/collections/ball-1?limit=0",
                "/api/collections/ball-1?limit=many",
            ],
            AUTH,
        )
    ]
    assert statuses == [404, 400, 404, 404, 404, 404, 404, 404, 400, 400]


def test_photos_need_the_token(data_dir: Path) -> None:
    statuses = [
        s for s, _ in _get_all(data_dir, ["/api/collections", "/data/ball-1/images/000001.jpg"], {})
    ]
    assert statuses == [401, 401]


def test_a_collection_downloads_as_a_zip_with_its_images_and_annotations(data_dir: Path) -> None:
    (zipped, missing, bad, no_token) = _get_all(
        data_dir,
        [
            "/api/collections/ball-1/zip",
            "/api/collections/nothing/zip",
            "/api/collections/..%2Fx/zip",
        ],
        AUTH,
    ) + _get_all(data_dir, ["/api/collections/ball-1/zip"], {})
    assert zipped[0] == 200
    with zipfile.ZipFile(io.BytesIO(zipped[1])) as archive:
        assert archive.testzip() is None
        names = set(archive.namelist())
        assert {f"ball-1/images/00000{k}.jpg" for k in (1, 2, 3)} <= names
        coco = json.loads(archive.read("ball-1/annotations.json"))
        assert len(coco["images"]) == 3 and len(coco["annotations"]) == 3
        lines = archive.read("ball-1/samples.jsonl").decode().splitlines()
        assert len(lines) == 3
    assert missing[0] == 404
    assert bad[0] in (400, 404)
    assert no_token[0] == 401
