"""The MJPEG fan-out: encode once per frame, newest frame only, clear errors."""

from __future__ import annotations

import asyncio

import cv2
import numpy as np
import pytest

from sketchpilot.clock import FakeClock
from sketchpilot.web.video import MjpegBroadcaster, encode_jpeg
from web_fakes import FakeDrone


def test_jpeg_encoding_round_trips_through_opencv() -> None:
    image = np.zeros((36, 64, 3), np.uint8)
    image[:, 32:] = (0, 0, 255)
    decoded = cv2.imdecode(np.frombuffer(encode_jpeg(image, 90), np.uint8), cv2.IMREAD_COLOR)
    assert decoded.shape == (36, 64, 3)
    assert decoded[18, 48, 2] > 200 and decoded[18, 8, 2] < 30


def test_quality_outside_1_to_100_is_refused() -> None:
    clock = FakeClock()
    with pytest.raises(ValueError, match="quality"):
        MjpegBroadcaster(FakeDrone(clock), clock, quality=0)


def test_frames_are_encoded_once_however_many_viewers_and_only_when_watched() -> None:
    calls: list[int] = []

    def counting_encoder(image: np.ndarray, quality: int) -> bytes:  # type: ignore[type-arg]
        calls.append(int(image[0, 0, 1]))
        return encode_jpeg(image, quality)

    async def scenario() -> tuple[int, int, int]:
        clock = FakeClock()
        drone = FakeDrone(clock)
        video = MjpegBroadcaster(drone, clock, encoder=counting_encoder)
        task = asyncio.create_task(video.run())
        await asyncio.sleep(0)
        drone.step(0.033)  # nobody watches: not encoded
        await asyncio.sleep(0.05)
        unwatched = len(calls)
        with video.viewer(), video.viewer(), video.viewer():
            for _ in range(5):
                drone.step(0.033)
                await asyncio.sleep(0.05)
        task.cancel()
        return unwatched, len(calls), video.latest.version

    unwatched, encoded, published = asyncio.run(scenario())
    assert unwatched == 0
    assert encoded == 5 and published == 5
