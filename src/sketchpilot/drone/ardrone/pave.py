"""PaVE framing of the video stream (TCP 5555): parsing and encoding. Pure.

Each video unit is a PaVE header ("PaVE", version, codec, header size, payload size,
dimensions, frame number, ...) followed by `payload_size` bytes of Annex-B H.264
(SDK video_encapsulation.h, packed, little-endian). The standard header is 64 bytes,
but 68 and 76 occur in real streams: the header-size field is always honoured and
the extension skipped. TCP reads do not line up with frames, so `PaveParser` buffers;
after garbage it skips forward to the next "PaVE" signature.
"""

from __future__ import annotations

import enum
import struct
from dataclasses import dataclass, fields

from sketchpilot.errors import MalformedPacket

SIGNATURE = b"PaVE"
BASE_HEADER_SIZE = 64
# Large enough for a 720p IDR frame; anything bigger is taken for garbage.
MAX_PAYLOAD_BYTES = 4 * 1024 * 1024
MAX_HEADER_SIZE = 1024

# signature, version, codec, header_size, payload_size, encoded w/h, display w/h,
# frame_number, timestamp, total_chunks, chunk_index, frame_type, control,
# stream_byte_position lw/uw, stream_id, total_slices, slice_index, header1/2 size,
# reserved2[2], advertised_size, reserved3[12]
_HEADER = struct.Struct("<4sBBHIHHHHIIBBBBIIHBBBB2sI12s")
assert _HEADER.size == BASE_HEADER_SIZE


class PaveError(MalformedPacket):
    """Bytes that are not a valid PaVE frame header."""


class VideoCodec(enum.IntEnum):
    UNKNOWN = 0
    VLIB = 1
    P264 = 2
    MPEG4_VISUAL = 3
    MPEG4_AVC = 4


class FrameType(enum.IntEnum):
    UNKNOWN = 0
    IDR = 1
    I = 2  # noqa: E741 (the SDK name)
    P = 3
    HEADERS = 4


CONTROL_ADVERTISEMENT = 1 << 0
CONTROL_LAST_FRAME = 1 << 1


@dataclass(frozen=True, slots=True)
class PaveHeader:
    """The fields of a PaVE header (the reserved padding is not kept).

    timestamp_ms: the drone's capture time in milliseconds (wraps at 2**32).
    header_size: 64 or more; bytes after the first 64 are an undocumented extension.
    """

    version: int = 2
    video_codec: int = VideoCodec.MPEG4_AVC
    header_size: int = BASE_HEADER_SIZE
    payload_size: int = 0
    encoded_stream_width: int = 640
    encoded_stream_height: int = 368
    display_width: int = 640
    display_height: int = 360
    frame_number: int = 0
    timestamp_ms: int = 0
    total_chunks: int = 1
    chunk_index: int = 0
    frame_type: int = FrameType.P
    control: int = 0
    stream_byte_position_lw: int = 0
    stream_byte_position_uw: int = 0
    stream_id: int = 1
    total_slices: int = 1
    slice_index: int = 0
    header1_size: int = 0
    header2_size: int = 0
    advertised_size: int = 0

    def __post_init__(self) -> None:
        widths = {"version": 8, "video_codec": 8, "header_size": 16, "payload_size": 32}
        widths.update(encoded_stream_width=16, encoded_stream_height=16)
        widths.update(display_width=16, display_height=16, frame_number=32, timestamp_ms=32)
        widths.update(total_chunks=8, chunk_index=8, frame_type=8, control=8)
        widths.update(stream_byte_position_lw=32, stream_byte_position_uw=32, stream_id=16)
        widths.update(total_slices=8, slice_index=8, header1_size=8, header2_size=8)
        widths.update(advertised_size=32)
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ValueError(f"PaveHeader.{f.name} must be an integer, got {value!r}")
            if not 0 <= value < 2 ** widths[f.name]:
                raise ValueError(f"PaveHeader.{f.name} = {value} does not fit its field")
        if not BASE_HEADER_SIZE <= self.header_size <= MAX_HEADER_SIZE:
            raise ValueError(
                f"PaVE header_size must be 64..{MAX_HEADER_SIZE}, got {self.header_size}"
            )

    @property
    def is_keyframe(self) -> bool:
        return self.frame_type in (FrameType.IDR, FrameType.I)

    def encode(self) -> bytes:
        """The header bytes (an extension beyond 64 bytes is sent as zeros)."""
        base = _HEADER.pack(
            SIGNATURE,
            self.version,
            self.video_codec,
            self.header_size,
            self.payload_size,
            self.encoded_stream_width,
            self.encoded_stream_height,
            self.display_width,
            self.display_height,
            self.frame_number,
            self.timestamp_ms,
            self.total_chunks,
            self.chunk_index,
            self.frame_type,
            self.control,
            self.stream_byte_position_lw,
            self.stream_byte_position_uw,
            self.stream_id,
            self.total_slices,
            self.slice_index,
            self.header1_size,
            self.header2_size,
            b"\0\0",
            self.advertised_size,
            b"\0" * 12,
        )
        return base + b"\0" * (self.header_size - BASE_HEADER_SIZE)


def parse_header(data: bytes) -> PaveHeader:
    """The header at the start of `data` (at least 64 bytes).

    Raises:
        PaveError: fewer than 64 bytes, a wrong signature, a header size below 64 or
        implausibly large, or a payload size above MAX_PAYLOAD_BYTES.
    """
    if len(data) < BASE_HEADER_SIZE:
        raise PaveError(f"a PaVE header needs 64 bytes, got {len(data)}")
    values = _HEADER.unpack_from(data)
    if values[0] != SIGNATURE:
        raise PaveError(f"bad PaVE signature {values[0]!r}, expected b'PaVE'")
    header_size, payload_size = values[3], values[4]
    if not BASE_HEADER_SIZE <= header_size <= MAX_HEADER_SIZE:
        raise PaveError(f"PaVE header size {header_size} is not in 64..{MAX_HEADER_SIZE}")
    if payload_size > MAX_PAYLOAD_BYTES:
        raise PaveError(f"PaVE payload size {payload_size} exceeds {MAX_PAYLOAD_BYTES}")
    kept = (*values[1:22], values[23])
    return PaveHeader(*kept)


def encode_frame(header: PaveHeader, payload: bytes) -> bytes:
    """Header and payload; the header's payload_size is set from the payload."""
    if header.payload_size != len(payload):
        header = _with_payload_size(header, len(payload))
    return header.encode() + payload


def _with_payload_size(header: PaveHeader, size: int) -> PaveHeader:
    values = {f.name: getattr(header, f.name) for f in fields(header)}
    values["payload_size"] = size
    return PaveHeader(**values)


@dataclass(frozen=True, slots=True)
class PaveFrame:
    """One video unit: its header and its H.264 payload (Annex-B)."""

    header: PaveHeader
    payload: bytes


class PaveParser:
    """Incremental parser of a PaVE byte stream.

    `feed(data)` returns the frames completed by `data`. Bytes that do not start a valid
    header are skipped up to the next "PaVE" signature and counted in `bytes_skipped`;
    the parser never raises on stream content.
    """

    def __init__(self) -> None:
        self._buffer = bytearray()
        self.bytes_skipped = 0
        self.frames_parsed = 0

    @property
    def buffered(self) -> int:
        return len(self._buffer)

    def feed(self, data: bytes) -> list[PaveFrame]:
        self._buffer += data
        frames: list[PaveFrame] = []
        buf = self._buffer
        while True:
            if not self._align():
                break
            if len(buf) < BASE_HEADER_SIZE:
                break
            try:
                header = parse_header(bytes(buf[:BASE_HEADER_SIZE]))
            except PaveError:
                # A "PaVE" inside garbage or a corrupted header: skip past this signature.
                del buf[:1]
                self.bytes_skipped += 1
                continue
            end = header.header_size + header.payload_size
            if len(buf) < end:
                break
            frames.append(PaveFrame(header, bytes(buf[header.header_size : end])))
            del buf[:end]
            self.frames_parsed += 1
        return frames

    def _align(self) -> bool:
        """Drop bytes before the first possible signature; False if more data is needed."""
        buf = self._buffer
        index = buf.find(SIGNATURE)
        if index < 0:
            # Keep a tail that may be the start of a signature split across reads.
            keep = 0
            for n in range(min(len(SIGNATURE) - 1, len(buf)), 0, -1):
                if buf.endswith(SIGNATURE[:n]):
                    keep = n
                    break
            self.bytes_skipped += len(buf) - keep
            del buf[: len(buf) - keep]
            return False
        if index:
            self.bytes_skipped += index
            del buf[:index]
        return True
