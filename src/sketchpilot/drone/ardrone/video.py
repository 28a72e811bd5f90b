"""H.264 for the AR.Drone video stream: decoding PaVE payloads, and encoding for the emulator.

Both use PyAV (FFmpeg). The decoder turns each PaVE frame's Annex-B payload into a
BGR image and waits for the first IDR frame, which carries SPS and PPS. The encoder
is libx264 with the zero-latency tuning: no B-frames and no look-ahead, so each frame
comes out as soon as it goes in, with SPS and PPS repeated before every IDR frame so
that a viewer can join at any keyframe.
"""

from __future__ import annotations

import logging
import time
from collections import deque
from dataclasses import dataclass
from fractions import Fraction

import av
import numpy as np
import numpy.typing as npt

from sketchpilot.drone.ardrone.pave import FrameType, PaveFrame

_log = logging.getLogger(__name__)

NAL_SPS = 7
NAL_PPS = 8
NAL_IDR = 5


def nal_units(payload: bytes) -> list[tuple[int, int, int]]:
    """The NAL units of an Annex-B payload: (type, start, end), start codes included."""
    starts: list[tuple[int, int]] = []  # (start code offset, NAL header offset)
    i = payload.find(b"\0\0\1")
    while i >= 0:
        code_start = i - 1 if i > 0 and payload[i - 1] == 0 else i
        starts.append((code_start, i + 3))
        i = payload.find(b"\0\0\1", i + 3)
    units: list[tuple[int, int, int]] = []
    for n, (code_start, nal) in enumerate(starts):
        end = starts[n + 1][0] if n + 1 < len(starts) else len(payload)
        if nal < len(payload):
            units.append((payload[nal] & 0x1F, code_start, end))
    return units


class H264Decoder:
    """Decodes PaVE frames to BGR images; drops frames until the first keyframe.

    `decode(frame)` returns the images completed by this frame (normally one). A
    corrupted payload is dropped and counted in `errors`, and decoding waits for the
    next keyframe; it never raises on stream content.
    """

    def __init__(self) -> None:
        self._codec = av.CodecContext.create("h264", "r")
        # Slice threads add no delay; frame threads would hold frames back.
        self._codec.thread_type = "SLICE"
        self._synced = False
        self.errors = 0
        self.decoded = 0
        self.decode_cpu_s = 0.0  # this thread's CPU time spent decoding (for benchmarks)

    def decode(self, frame: PaveFrame) -> list[npt.NDArray[np.uint8]]:
        if not frame.payload:
            return []
        if not self._synced:
            if frame.header.frame_type != FrameType.IDR and not _has_sps(frame.payload):
                return []
            self._synced = True
        start = time.thread_time()
        try:
            images = [
                np.ascontiguousarray(f.to_ndarray(format="bgr24"), dtype=np.uint8)
                for f in self._codec.decode(av.Packet(frame.payload))
            ]
        except (av.FFmpegError, ValueError) as exc:
            self.errors += 1
            self._synced = False
            _log.debug("dropped an undecodable H.264 frame %d: %s", frame.header.frame_number, exc)
            return []
        finally:
            self.decode_cpu_s += time.thread_time() - start
        self.decoded += len(images)
        return images


def _has_sps(payload: bytes) -> bool:
    return any(kind == NAL_SPS for kind, _, _ in nal_units(payload[:256]))


class CaptureClock:
    """Maps the drone's frame timestamps (milliseconds on its own clock) to our clock.

    The offset between the clocks is taken as the smallest (arrival - timestamp) seen
    over the last `window` frames: a frame's capture time is then its timestamp plus
    that offset, that is, its arrival time less the excess over the quickest delivery.
    That is never later than the arrival, and it keeps frame intervals as the camera
    made them rather than as the network delivered them. The window lets the offset
    follow a slow drift of the drone's clock; a timestamp that jumps back (the drone
    restarted) starts afresh.
    """

    def __init__(self, window: int = 300) -> None:
        if window < 1:
            raise ValueError(f"window must be at least 1, got {window}")
        self._window = window
        self._offsets: deque[float] = deque()
        self._last_ms: int | None = None

    def capture_time_s(self, timestamp_ms: int, arrival_s: float) -> float:
        if self._last_ms is not None and timestamp_ms < self._last_ms:
            self._offsets.clear()  # wrapped or restarted
        self._last_ms = timestamp_ms
        self._offsets.append(arrival_s - timestamp_ms / 1000.0)
        if len(self._offsets) > self._window:
            self._offsets.popleft()
        return min(arrival_s, timestamp_ms / 1000.0 + min(self._offsets))


@dataclass(frozen=True, slots=True)
class EncodedFrame:
    """One encoded picture: Annex-B bytes, whether it is an IDR frame, SPS/PPS sizes."""

    payload: bytes
    keyframe: bool
    sps_size: int = 0
    pps_size: int = 0


class H264Encoder:
    """libx264, zero-latency tuning, ultrafast preset; one output per input frame.

    width_px, height_px: the picture size (even numbers). keyframe_interval: frames
    between IDR frames. bitrate_bps: target bit rate.
    """

    def __init__(
        self,
        width_px: int = 640,
        height_px: int = 360,
        *,
        fps: float = 30.0,
        keyframe_interval: int = 30,
        bitrate_bps: int = 1_000_000,
    ) -> None:
        if width_px <= 0 or height_px <= 0 or width_px % 2 or height_px % 2:
            raise ValueError(f"picture size must be positive and even, got {width_px}x{height_px}")
        if not fps > 0 or keyframe_interval < 1 or bitrate_bps <= 0:
            raise ValueError("fps, keyframe_interval and bitrate_bps must be positive")
        codec = av.CodecContext.create("libx264", "w")
        codec.width = width_px
        codec.height = height_px
        codec.pix_fmt = "yuv420p"
        codec.time_base = Fraction(1, 1000)
        codec.framerate = Fraction(fps).limit_denominator(1000)
        codec.gop_size = keyframe_interval
        codec.bit_rate = bitrate_bps
        codec.thread_count = 1
        codec.options = {"preset": "ultrafast", "tune": "zerolatency", "repeat-headers": "1"}
        codec.open()
        self._codec = codec
        self.width_px = width_px
        self.height_px = height_px
        self._pts = 0
        self._force_keyframe = False

    def request_keyframe(self) -> None:
        """Make the next frame an IDR frame (for a viewer that just joined)."""
        self._force_keyframe = True

    def encode(self, image: npt.NDArray[np.uint8], time_s: float) -> list[EncodedFrame]:
        """Encode one (height, width, 3) uint8 BGR image taken at `time_s`."""
        if image.shape != (self.height_px, self.width_px, 3) or image.dtype != np.uint8:
            raise ValueError(
                f"expected a ({self.height_px}, {self.width_px}, 3) uint8 image, "
                f"got {image.shape} {image.dtype}"
            )
        frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="bgr24")
        frame = frame.reformat(format="yuv420p")
        pts = max(self._pts + 1, round(time_s * 1000))
        frame.pts = self._pts = pts
        if self._force_keyframe:
            frame.pict_type = av.video.frame.PictureType.I
            self._force_keyframe = False
        return [_encoded(bytes(p)) for p in self._codec.encode(frame)]


def _encoded(payload: bytes) -> EncodedFrame:
    sps = pps = 0
    keyframe = False
    for kind, start, end in nal_units(payload):
        if kind == NAL_SPS and not sps:
            sps = end - start
        elif kind == NAL_PPS and not pps:
            pps = end - start
        elif kind == NAL_IDR:
            keyframe = True
    return EncodedFrame(payload, keyframe, min(sps, 255), min(pps, 255))
