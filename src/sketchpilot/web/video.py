"""MJPEG fan-out: each camera frame JPEG-encoded once, sent to every viewer.

`MjpegBroadcaster.run()` reads `drone.frames()`, encodes each frame (in a worker
thread, so the event loop and the 100 Hz control loop keep running; OpenCV releases
the GIL while encoding) only while someone watches, and publishes the finished part in
a `Latest`: every viewer always gets the newest part, and a slow viewer skips parts
rather than building a queue.

The wire format is `multipart/x-mixed-replace`. Each published part is the JPEG
followed at once by the boundary and the *next* part's headers: Chromium displays a
part only once it has read the headers of the next one, so sending them early saves a
whole frame of latency (DESIGN.md: 6-7 ms instead of about 40 ms at 30 fps).
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import math
from collections import deque
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import cv2
import numpy as np
import numpy.typing as npt
from aiohttp import web

from sketchpilot.clock import Clock
from sketchpilot.drone.api import Drone, Frame
from sketchpilot.errors import LinkLost
from sketchpilot.latest import Latest

log = logging.getLogger(__name__)

BOUNDARY = "sketchpilotframe"
_PART_HEADERS = f"--{BOUNDARY}\r\nContent-Type: image/jpeg\r\n\r\n".encode()
# What follows every JPEG: the end of its part, then the next part's headers.
_PART_TAIL = b"\r\n" + _PART_HEADERS


@dataclass(frozen=True, slots=True)
class EncodedFrame:
    """A frame ready to send: `part` is the JPEG plus the next part's headers."""

    frame_id: int
    time_s: float
    part: bytes
    width_px: int
    height_px: int


def encode_jpeg(image: npt.NDArray[np.uint8], quality: int) -> bytes:
    """JPEG bytes of a (H, W, 3) uint8 BGR image.

    Raises:
        ValueError: OpenCV could not encode it.
    """
    ok, buffer = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError(f"could not JPEG-encode an image of shape {image.shape}")
    return bytes(buffer)


def mjpeg_part(jpeg: bytes) -> bytes:
    """A JPEG as a published part: the JPEG, then the next part's headers."""
    return jpeg + _PART_TAIL


class MjpegFanout:
    """Send the newest published part to every viewer (see the module docstring);
    `publish` takes parts encoded elsewhere (a drone node's JPEG, relayed).

    window: the newest `window` frames are kept for the capture-to-send figures.
    """

    def __init__(self, clock: Clock, *, window: int = 60) -> None:
        self._clock = clock
        self._latest: Latest[EncodedFrame] = Latest()
        self._viewers = 0
        self._send_delays_s: deque[float] = deque(maxlen=window)

    @property
    def latest(self) -> Latest[EncodedFrame]:
        return self._latest

    @property
    def viewers(self) -> int:
        return self._viewers

    @contextlib.contextmanager
    def viewer(self) -> Iterator[None]:
        """Count one viewer while inside: frames are encoded only while someone watches."""
        self._viewers += 1
        try:
            yield
        finally:
            self._viewers -= 1

    def publish(self, encoded: EncodedFrame) -> None:
        self._latest.publish(encoded)

    def latency_ms(self) -> float | None:
        """Median capture-to-sent delay over the recent window, in ms (None if no data)."""
        if not self._send_delays_s:
            return None
        ordered = sorted(self._send_delays_s)
        return 1000.0 * ordered[len(ordered) // 2]

    async def stream(self, request: web.Request) -> web.StreamResponse:
        """The `/video.mjpg` handler: the live camera until the viewer goes away."""
        response = web.StreamResponse(
            headers={
                "Content-Type": f"multipart/x-mixed-replace; boundary={BOUNDARY}",
                "Cache-Control": "no-store, no-cache, must-revalidate",
                "Pragma": "no-cache",
                "X-Content-Type-Options": "nosniff",
            }
        )
        await response.prepare(request)
        with self.viewer():
            try:
                await response.write(_PART_HEADERS)
                seen = 0
                # The newest frame at once (if any), then every newer one.
                if self._latest.version > 0 and self._latest.value is not None:
                    seen = self._latest.version - 1
                while True:
                    try:
                        seen, encoded = await self._latest.next(seen)
                    except (StopAsyncIteration, LinkLost):
                        break
                    await response.write(encoded.part)
                    delay_s = self._clock.now_s() - encoded.time_s
                    if math.isfinite(delay_s):
                        self._send_delays_s.append(max(0.0, delay_s))
            except ConnectionResetError:
                pass  # the viewer closed the page
        return response


class MjpegBroadcaster(MjpegFanout):
    """Encode once, fan out to every viewer; see the module docstring.

    quality: JPEG quality 1-100. latency window: the newest `window` frames are kept
    for the capture-to-send figures.
    """

    def __init__(
        self,
        drone: Drone,
        clock: Clock,
        *,
        quality: int = 80,
        window: int = 60,
        encoder: Callable[[npt.NDArray[np.uint8], int], bytes] = encode_jpeg,
    ) -> None:
        if not 1 <= quality <= 100:
            raise ValueError(f"JPEG quality must be 1-100, got {quality}")
        super().__init__(clock, window=window)
        self._drone = drone
        self._quality = quality
        self._encoder = encoder
        self._encode_times_s: deque[float] = deque(maxlen=window)
        self._frame_times_s: deque[float] = deque(maxlen=window)
        self.frames_encoded = 0

    def fps(self) -> float:
        """Frames per second received from the drone over the recent window."""
        times = self._frame_times_s
        if len(times) < 2 or times[-1] <= times[0]:
            return 0.0
        return (len(times) - 1) / (times[-1] - times[0])

    async def run(self) -> None:
        """Read frames until the drone's stream ends (cancel to stop)."""
        try:
            async for frame in self._drone.frames():
                self._frame_times_s.append(frame.time_s)
                if self._viewers == 0:
                    continue
                await self._publish(frame)
        except LinkLost as exc:
            log.warning("video stream ended: %s", exc)
            self._latest.close(exc)
            return
        self._latest.close()

    async def _publish(self, frame: Frame) -> None:
        start_s = self._clock.now_s()
        try:
            jpeg = await asyncio.to_thread(self._encoder, frame.image, self._quality)
        except ValueError as exc:
            log.warning("dropped frame %d: %s", frame.frame_id, exc)
            return
        self._encode_times_s.append(self._clock.now_s() - start_s)
        self.frames_encoded += 1
        self._latest.publish(
            EncodedFrame(
                frame.frame_id, frame.time_s, mjpeg_part(jpeg), frame.width_px, frame.height_px
            )
        )
