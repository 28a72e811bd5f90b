"""Tello video on UDP 11111: datagrams -> H.264 access units -> BGR images.

The drone sends a raw H.264 Annex-B stream (no container), 960x720, each frame cut into
1460-byte datagrams; a datagram shorter than 1460 bytes ends a frame (the official
Tello_Video sample and tello_ros's video_socket.cpp both reassemble this way).
`VideoReassembler` is pure; `H264Decoder` wraps PyAV's decoder; `packetize` is the
sender's side, for the emulator.
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from fractions import Fraction

import av
import numpy as np
import numpy.typing as npt

from sketchpilot.errors import MalformedPacket

logger = logging.getLogger(__name__)

VIDEO_DATAGRAM_BYTES = 1460
FRAME_WIDTH_PX = 960
FRAME_HEIGHT_PX = 720
# A keyframe is about 35 kB; anything far bigger means frame ends were lost.
MAX_FRAME_BYTES = 1 << 20


class TelloVideoError(MalformedPacket):
    """The video stream cannot be decoded (not H.264, or a frame too large)."""


class VideoReassembler:
    """Joins video datagrams into frames: a datagram under 1460 bytes ends one."""

    def __init__(self, max_frame_bytes: int = MAX_FRAME_BYTES) -> None:
        if max_frame_bytes < VIDEO_DATAGRAM_BYTES:
            raise ValueError(f"max_frame_bytes must be >= {VIDEO_DATAGRAM_BYTES}")
        self._parts: list[bytes] = []
        self._size = 0
        self._max = max_frame_bytes
        self.dropped_bytes = 0
        """Bytes thrown away because a frame grew past `max_frame_bytes`."""

    def feed(self, datagram: bytes) -> bytes | None:
        """Add one datagram; returns a whole frame when this datagram ends one."""
        self._parts.append(datagram)
        self._size += len(datagram)
        if self._size > self._max:
            # The short datagram that ends a frame was lost too often: start over.
            self.dropped_bytes += self._size
            self._parts.clear()
            self._size = 0
            return None
        if len(datagram) >= VIDEO_DATAGRAM_BYTES:
            return None
        frame = b"".join(self._parts)
        self._parts.clear()
        self._size = 0
        return frame or None


def packetize(access_unit: bytes) -> Iterator[bytes]:
    """Cut one encoded frame into datagrams as a Tello does.

    Every datagram but the last is 1460 bytes; when the frame's size is a multiple of
    1460 a zero byte is appended (H.264 Annex B allows trailing zero bytes) so that the
    last datagram is short and still ends the frame.
    """
    if len(access_unit) % VIDEO_DATAGRAM_BYTES == 0:
        access_unit += b"\x00"
    for start in range(0, len(access_unit), VIDEO_DATAGRAM_BYTES):
        yield access_unit[start : start + VIDEO_DATAGRAM_BYTES]


# H.264 NAL unit types (ITU-T H.264 table 7-1): 1-5 carry picture slices.
NAL_SPS = 7
NAL_PPS = 8
_VCL_TYPES = range(1, 6)


def nal_units(data: bytes) -> list[bytes]:
    """Split Annex-B bytes at their start codes (3 or 4 bytes, kept with each unit)."""
    starts: list[int] = []
    i = data.find(b"\x00\x00\x01")
    while i >= 0:
        starts.append(i - 1 if i > 0 and data[i - 1] == 0 else i)
        i = data.find(b"\x00\x00\x01", i + 3)
    if not starts:
        return [data] if data else []
    units = [data[a:b] for a, b in zip(starts, [*starts[1:], len(data)], strict=True)]
    return [data[: starts[0]], *units] if starts[0] > 0 else units


def nal_type(unit: bytes) -> int | None:
    """The type of a NAL unit that starts with its start code, or None."""
    header = unit.find(b"\x00\x00\x01")
    if header < 0 or header + 3 >= len(unit):
        return None
    return unit[header + 3] & 0x1F


def has_picture(data: bytes) -> bool:
    """True when the bytes hold at least one slice (not only SPS, PPS or SEI)."""
    return any(nal_type(unit) in _VCL_TYPES for unit in nal_units(data))


class H264Decoder:
    """Decodes Annex-B H.264 access units to BGR uint8 images.

    Each call takes one reassembled frame and decodes it as one packet. A Tello sends
    SPS and PPS in short datagrams of their own before each keyframe: units without a
    picture are held and sent with the next one. (Going through PyAV's parser instead
    would hold every frame back until the next one's start code arrived: one frame of
    latency.) Before the first SPS/PPS/IDR nothing comes out; data that does not decode
    is counted in `errors` and skipped, as a stream joined mid-way starts with some.
    """

    # Parameter sets are a few dozen bytes; anything bigger without a picture is junk.
    _MAX_HELD_BYTES = 4096

    def __init__(self) -> None:
        self._codec = av.CodecContext.create("h264", "r")
        self._held = b""
        self.errors = 0

    def decode(self, access_unit: bytes) -> list[npt.NDArray[np.uint8]]:
        """Decode one access unit; returns the images it completes, (H, W, 3) BGR."""
        if not access_unit:
            return []
        if not has_picture(access_unit):
            self._held = (self._held + access_unit)[-self._MAX_HELD_BYTES :]
            return []
        data, self._held = self._held + access_unit, b""
        try:
            frames = self._codec.decode(av.Packet(data))
            return [np.ascontiguousarray(f.to_ndarray(format="bgr24")) for f in frames]
        except (av.error.InvalidDataError, ValueError) as exc:
            self.errors += 1
            logger.debug("skipping undecodable video: %s", exc)
            return []


class H264Encoder:
    """Encodes BGR images to Annex-B H.264 access units, tuned for low latency.

    x264's zerolatency tuning (no B-frames, no lookahead) makes every image come out as
    one access unit at once; a keyframe (with SPS and PPS in-band) every `gop_frames`
    lets a client that joins late start decoding within that many frames.

    Raises:
        ValueError: a size that H.264 4:2:0 cannot carry (odd or not positive).
    """

    def __init__(
        self,
        width_px: int = FRAME_WIDTH_PX,
        height_px: int = FRAME_HEIGHT_PX,
        *,
        fps: int = 30,
        gop_frames: int = 30,
        bitrate_bps: int = 1_500_000,
    ) -> None:
        if width_px <= 0 or height_px <= 0 or width_px % 2 or height_px % 2:
            raise ValueError(f"frame size must be positive and even, got {width_px}x{height_px}")
        if fps <= 0 or gop_frames <= 0 or bitrate_bps <= 0:
            raise ValueError("fps, gop_frames and bitrate_bps must be positive")
        codec = av.CodecContext.create("libx264", "w")
        codec.width = width_px
        codec.height = height_px
        codec.pix_fmt = "yuv420p"
        codec.time_base = Fraction(1, fps)
        codec.framerate = Fraction(fps, 1)
        codec.gop_size = gop_frames
        codec.bit_rate = bitrate_bps
        codec.options = {"preset": "ultrafast", "tune": "zerolatency", "bf": "0"}
        self._codec = codec
        self._pts = 0
        self.width_px = width_px
        self.height_px = height_px

    def encode(self, image: npt.NDArray[np.uint8]) -> bytes:
        """One (height_px, width_px, 3) BGR image -> one access unit (maybe empty)."""
        if image.shape != (self.height_px, self.width_px, 3) or image.dtype != np.uint8:
            raise ValueError(
                f"expected a ({self.height_px}, {self.width_px}, 3) uint8 image, "
                f"got {image.shape} {image.dtype}"
            )
        frame = av.VideoFrame.from_ndarray(image, format="bgr24")
        frame.pts = self._pts
        self._pts += 1
        return b"".join(bytes(p) for p in self._codec.encode(frame))
