from __future__ import annotations

import contextlib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sketchpilot.drone.ardrone.pave import (
    FrameType,
    PaveError,
    PaveFrame,
    PaveHeader,
    PaveParser,
    encode_frame,
    parse_header,
)
from sketchpilot.drone.ardrone.video import CaptureClock, H264Decoder, H264Encoder

# Real AR.Drone captures (provenance and expected values in their SOURCE.md) are read
# from the shared folder beside the project, not copied into it.
FIXTURES = Path(__file__).resolve().parents[4].parent / "shared" / "fixtures" / "ardrone"
if not FIXTURES.is_dir():
    pytest.skip(f"the AR.Drone captures are not at {FIXTURES}", allow_module_level=True)


def _frames(name: str, chunk: int = 1000) -> tuple[PaveParser, list[object]]:
    data = (FIXTURES / name).read_bytes()
    parser = PaveParser()
    frames: list[object] = []
    for i in range(0, len(data), chunk):
        frames += parser.feed(data[i : i + chunk])
    return parser, frames


def test_pave_bin_splits_into_twenty_frames_with_the_listed_first_header() -> None:
    parser, frames = _frames("pave.bin", chunk=777)
    assert len(frames) == 20
    assert parser.bytes_skipped == 0 and parser.buffered == 0
    h = frames[0].header  # type: ignore[attr-defined]
    assert (h.version, h.video_codec, h.header_size, h.payload_size) == (2, 4, 64, 2632)
    assert (h.encoded_stream_width, h.encoded_stream_height) == (640, 368)
    assert (h.display_width, h.display_height) == (640, 360)
    assert (h.frame_number, h.timestamp_ms) == (17368, 1792570814)
    assert (h.total_chunks, h.chunk_index, h.frame_type, h.control) == (1, 0, 3, 0)
    assert (h.stream_byte_position_lw, h.stream_byte_position_uw, h.stream_id) == (72366960, 0, 5)
    assert (h.total_slices, h.slice_index, h.header1_size, h.header2_size) == (1, 0, 0, 0)
    assert h.advertised_size == 2632
    assert len(frames[0].payload) == 2632  # type: ignore[attr-defined]
    numbers = [f.header.frame_number for f in frames]  # type: ignore[attr-defined]
    assert numbers == [17368, *range(17563, 17582)]
    idr = [i for i, f in enumerate(frames) if f.header.frame_type == FrameType.IDR]  # type: ignore[attr-defined]
    assert idr == [3, 18]


def test_pave_68_honours_the_header_size_field() -> None:
    _, frames = _frames("pave-68.bin")
    assert len(frames) == 5
    h = frames[0].header  # type: ignore[attr-defined]
    assert (h.header_size, h.payload_size, h.frame_number, h.timestamp_ms) == (
        68,
        10180,
        245401,
        8015353,
    )
    assert (h.frame_type, h.stream_id, h.header1_size, h.header2_size) == (1, 1, 14, 10)
    assert h.stream_byte_position_lw == 1009151980
    assert frames[0].payload[:5] == b"\0\0\0\x01\x67"  # type: ignore[attr-defined]
    assert [f.header.frame_number for f in frames] == list(range(245401, 245406))  # type: ignore[attr-defined]
    assert [f.header.frame_type for f in frames][1:] == [3, 3, 3, 3]  # type: ignore[attr-defined]


def test_the_76_byte_version_3_header_parses() -> None:
    _, frames = _frames("1-frame.pave")
    assert len(frames) == 1
    h = frames[0].header  # type: ignore[attr-defined]
    assert (h.version, h.header_size, h.frame_number, h.timestamp_ms) == (3, 76, 6715, 224820)
    assert (h.display_width, h.display_height) == (640, 360)
    assert (h.encoded_stream_width, h.encoded_stream_height) == (640, 368)
    assert (h.frame_type, h.slice_index) == (1, 0)
    assert len(frames[0].payload) == 13556  # type: ignore[attr-defined]


@pytest.mark.parametrize(
    ("name", "images"), [("pave.bin", 17), ("pave-68.bin", 5), ("1-frame.pave", 1)]
)
def test_fixture_video_decodes_to_images_from_the_first_idr_frame(name: str, images: int) -> None:
    _, frames = _frames(name)
    decoder = H264Decoder()
    decoded = [im for f in frames for im in decoder.decode(f)]  # type: ignore[arg-type]
    assert len(decoded) == images
    assert decoder.errors == 0
    for image in decoded:
        assert image.shape == (360, 640, 3) and image.dtype == np.uint8
    assert float(decoded[0].std()) > 5.0  # a real picture, not a flat grey


def test_a_header_without_the_signature_is_a_signature_error() -> None:
    data = (FIXTURES / "pave-68.bin").read_bytes()[:68]
    with pytest.raises(PaveError, match="signature"):
        parse_header(b"PaVF" + data[4:])


def test_the_parser_resynchronises_on_the_signature_after_garbage() -> None:
    data = (FIXTURES / "pave-68.bin").read_bytes()
    first_end = 68 + 10180
    junk = b"\x00garbage PaVE but not a header"
    stream = b"xxPaV" + data[:first_end] + junk + data[first_end:]
    parser = PaveParser()
    frames = [f for i in range(0, len(stream), 333) for f in parser.feed(stream[i : i + 333])]
    assert [f.header.frame_number for f in frames] == list(range(245401, 245406))
    assert parser.bytes_skipped == 5 + len(junk)


def test_a_frame_cut_in_the_middle_of_its_signature_still_parses() -> None:
    data = (FIXTURES / "1-frame.pave").read_bytes()
    parser = PaveParser()
    assert parser.feed(b"junk" + data[:2]) == []
    frames = parser.feed(data[2:])
    assert len(frames) == 1 and parser.bytes_skipped == 4


@settings(deadline=None)  # no time limit: CI machines are shared
@given(st.binary(max_size=3000), st.integers(1, 500))
def test_random_bytes_never_make_the_stream_parser_raise(data: bytes, chunk: int) -> None:
    parser = PaveParser()
    for i in range(0, len(data), chunk):
        parser.feed(data[i : i + chunk])
    assert parser.buffered <= len(data)


@settings(deadline=None)  # no time limit: CI machines are shared
@given(st.binary(min_size=64, max_size=200))
def test_random_headers_raise_only_pave_error(data: bytes) -> None:
    with contextlib.suppress(PaveError):
        parse_header(b"PaVE" + data[4:])


@settings(deadline=None)  # no time limit: CI machines are shared
@given(
    st.integers(0, 2**32 - 1),
    st.integers(0, 2**32 - 1),
    st.sampled_from([64, 68, 76]),
    st.binary(max_size=300),
)
def test_encode_then_parse_round_trips_a_frame(
    number: int, stamp: int, size: int, payload: bytes
) -> None:
    header = PaveHeader(
        frame_number=number, timestamp_ms=stamp, header_size=size, frame_type=FrameType.IDR
    )
    frames = PaveParser().feed(encode_frame(header, payload))
    assert len(frames) == 1
    assert frames[0].payload == payload
    got = frames[0].header
    assert (got.frame_number, got.timestamp_ms, got.header_size, got.payload_size) == (
        number,
        stamp,
        size,
        len(payload),
    )


def test_invalid_header_fields_are_refused() -> None:
    with pytest.raises(ValueError):
        PaveHeader(header_size=32)
    with pytest.raises(ValueError):
        PaveHeader(frame_number=-1)
    with pytest.raises(ValueError):
        PaveHeader(version=256)


def test_encoded_video_in_pave_frames_decodes_to_the_same_picture() -> None:
    encoder = H264Encoder(640, 360, keyframe_interval=10)
    decoder = H264Decoder()
    rng = np.random.default_rng(3)
    base = rng.integers(0, 255, size=(45, 80, 3), dtype=np.uint8)
    image = np.kron(base, np.ones((8, 8, 1), dtype=np.uint8))
    stream = b""
    for i in range(12):
        for enc in encoder.encode(image, i / 30):
            kind = FrameType.IDR if enc.keyframe else FrameType.P
            header = PaveHeader(
                frame_number=i,
                frame_type=kind,
                header1_size=enc.sps_size,
                header2_size=enc.pps_size,
            )
            stream += encode_frame(header, enc.payload)
    frames = PaveParser().feed(stream)
    assert len(frames) == 12
    assert frames[0].header.frame_type == FrameType.IDR and frames[0].header.header1_size > 0
    assert frames[10].header.frame_type == FrameType.IDR
    decoded = [im for f in frames for im in decoder.decode(f)]
    assert len(decoded) == 12
    error = np.abs(decoded[-1].astype(int) - image.astype(int)).mean()
    assert error < 12.0


def test_the_decoder_skips_frames_until_a_keyframe_and_survives_garbage() -> None:
    _, frames = _frames("pave-68.bin")
    decoder = H264Decoder()
    assert decoder.decode(frames[1]) == []  # type: ignore[arg-type]  # a P-frame first: waits
    broken = type(frames[0])(frames[0].header, b"\0\0\0\x01\x65" + bytes(200))  # type: ignore[attr-defined]
    decoder.decode(broken)  # must not raise
    assert len(decoder.decode(frames[0])) <= 1  # type: ignore[arg-type]


@settings(deadline=None)  # no time limit: CI machines are shared
@given(st.lists(st.integers(1, 5000), min_size=1, max_size=60))
def test_any_split_of_the_stream_gives_the_same_frames(cuts: list[int]) -> None:
    data = (FIXTURES / "pave.bin").read_bytes()
    parser = PaveParser()
    frames = []
    pos = 0
    for size in cuts:
        frames += parser.feed(data[pos : pos + size])
        pos += size
    frames += parser.feed(data[pos:])
    assert len(frames) == 20
    assert sum(len(f.payload) + f.header.header_size for f in frames) == len(data)
    assert parser.buffered == 0 and parser.bytes_skipped == 0


def test_capture_times_keep_the_cameras_intervals_despite_network_jitter() -> None:
    clock = CaptureClock(window=50)
    delays = [0.020, 0.045, 0.021, 0.080, 0.020, 0.030]  # arrival delay of each frame
    base_s = 100.0  # our clock when the drone's clock read 0
    times = [
        clock.capture_time_s(i * 33, base_s + i * 0.033 + delay) for i, delay in enumerate(delays)
    ]
    # Once the quickest delivery (20 ms) has been seen, frames are 33 ms apart.
    assert times[4] - times[2] == pytest.approx(0.066)
    assert times[5] - times[4] == pytest.approx(0.033)
    for i, t in enumerate(times):
        assert t <= base_s + i * 0.033 + delays[i]  # never later than the arrival
    # The drone restarts its clock: the estimate starts afresh instead of going wrong.
    assert clock.capture_time_s(0, 200.0) == 200.0


@settings(deadline=None, max_examples=60)  # no time limit: CI machines are shared
@given(st.binary(max_size=2000), st.sampled_from([FrameType.IDR, FrameType.P]))
def test_random_h264_payloads_never_make_the_decoder_raise(payload: bytes, kind: int) -> None:
    decoder = H264Decoder()
    frame = PaveFrame(PaveHeader(frame_type=kind), b"\0\0\0\x01\x67" + payload)
    for image in decoder.decode(frame):
        assert image.ndim == 3 and image.dtype == np.uint8
