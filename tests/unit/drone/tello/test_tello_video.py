from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pytest
from hypothesis import given
from hypothesis import strategies as st

from sketchpilot.drone.tello.video import (
    VIDEO_DATAGRAM_BYTES,
    H264Decoder,
    H264Encoder,
    VideoReassembler,
    packetize,
)


def test_a_short_datagram_ends_a_frame() -> None:
    video = VideoReassembler()
    assert video.feed(b"a" * 1460) is None
    assert video.feed(b"b" * 1460) is None
    assert video.feed(b"c" * 10) == b"a" * 1460 + b"b" * 1460 + b"c" * 10
    assert video.feed(b"d" * 8) == b"d" * 8


def test_an_empty_datagram_ends_a_frame_without_making_an_empty_one() -> None:
    video = VideoReassembler()
    assert video.feed(b"") is None
    assert video.feed(b"x" * 1460) is None
    assert video.feed(b"") == b"x" * 1460


def test_a_frame_that_never_ends_is_dropped_rather_than_growing_forever() -> None:
    video = VideoReassembler(max_frame_bytes=4 * 1460)
    for _ in range(5):
        assert video.feed(b"z" * 1460) is None
    assert video.dropped_bytes == 5 * 1460
    assert video.feed(b"ok") == b"ok"


@given(st.binary(min_size=0, max_size=10_000))
def test_packetized_frames_reassemble_to_the_same_bytes(access_unit: bytes) -> None:
    datagrams = list(packetize(access_unit))
    assert all(len(d) == VIDEO_DATAGRAM_BYTES for d in datagrams[:-1])
    assert len(datagrams[-1]) < VIDEO_DATAGRAM_BYTES
    video = VideoReassembler()
    outputs = [video.feed(d) for d in datagrams]
    assert outputs[:-1] == [None] * (len(datagrams) - 1)
    whole = outputs[-1]
    if len(access_unit) % VIDEO_DATAGRAM_BYTES == 0:
        assert whole == access_unit + b"\x00"  # Annex B trailing zero byte
    else:
        assert whole == access_unit


def _scene(i: int) -> npt.NDArray[np.uint8]:
    image = np.full((720, 960, 3), 40, np.uint8)
    image[200:400, 100 + 10 * i : 300 + 10 * i] = (0, 0, 255)  # a red square moving right
    return image


def test_encoded_frames_sent_as_datagrams_decode_to_960x720_images_without_delay() -> None:
    encoder = H264Encoder(gop_frames=10)
    decoder = H264Decoder()
    video = VideoReassembler()
    decoded = []
    for i in range(12):
        per_frame = []
        for datagram in packetize(encoder.encode(_scene(i))):
            access_unit = video.feed(datagram)
            if access_unit is not None:
                per_frame += decoder.decode(access_unit)
        assert len(per_frame) == 1  # each frame comes out as soon as it is complete
        decoded += per_frame
    assert decoder.errors == 0
    last = decoded[-1]
    assert last.shape == (720, 960, 3) and last.dtype == np.uint8
    # The square is where it was drawn: red inside, grey outside.
    b, g, r = last[300, 100 + 10 * 11 + 100].astype(int)
    assert r > 200 and g < 60 and b < 60
    assert abs(int(last[600, 50, 2]) - 40) < 10


def test_a_decoder_joining_mid_stream_starts_at_the_next_keyframe() -> None:
    encoder = H264Encoder(gop_frames=5)
    units = [encoder.encode(_scene(i)) for i in range(12)]
    decoder = H264Decoder()
    counts = [len(decoder.decode(unit)) for unit in units[2:]]
    assert counts[:3] == [0, 0, 0]  # frames 2-4 need frame 0, never seen
    assert counts[3:] == [1] * 7  # frame 5 is a keyframe


@pytest.mark.parametrize("data", [b"\x00\x00\x00\x01\x65garbage", b"\xff" * 3000, b"\x00"])
def test_garbage_video_is_counted_and_skipped_not_raised(data: bytes) -> None:
    decoder = H264Decoder()
    assert decoder.decode(data) == []
    encoder = H264Encoder(gop_frames=1)
    assert len(decoder.decode(encoder.encode(_scene(0)))) == 1


def test_the_encoder_checks_its_size_and_its_input() -> None:
    with pytest.raises(ValueError, match="even"):
        H264Encoder(961, 720)
    encoder = H264Encoder(64, 48)
    with pytest.raises(ValueError, match="uint8"):
        encoder.encode(np.zeros((720, 960, 3), np.uint8))
