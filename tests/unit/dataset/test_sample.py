from __future__ import annotations

import json

import pytest
from dataset_fakes import telemetry
from hypothesis import given
from hypothesis import strategies as st

from sketchpilot.dataset.sample import DatasetSample, image_file_name, index_of_image_file
from sketchpilot.geometry import BoxPx, Pose


def full_sample() -> DatasetSample:
    return DatasetSample(
        index=42,
        width_px=640,
        height_px=360,
        box_px=BoxPx(100.5, 80.25, 60, 40),
        psr=23.5,
        capture_time_s=12.75,
        frame_id=382,
        label="soccer ball",
        telemetry=telemetry(12.7, yaw_rad=1.0),
        truth_pose=Pose(1.0, 2.0, 1.5, 1.0, 0.01, -0.02),
        target_bearing_rad=0.9,
    )


def test_a_sample_survives_a_json_line_round_trip() -> None:
    sample = full_sample()
    line = sample.to_json_line()
    assert line.endswith(b"\n") and line.count(b"\n") == 1
    assert DatasetSample.from_json_line(line) == sample
    assert json.loads(line)["image_file"] == "images/000042.jpg"


def test_image_names_have_six_digits() -> None:
    assert image_file_name(1) == "images/000001.jpg"
    assert index_of_image_file("images/001234.jpg") == 1234
    assert index_of_image_file("images/.001234.jpg.tmp") is None
    with pytest.raises(ValueError):
        image_file_name(0)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"version": 99}, "version"),
        ({"psr": "high"}, "psr must be a number"),
        ({"box_px": {"x": 1}}, "missing field 'y'"),
        ({"image_file": "../x.jpg"}, "names image"),
        ({"telemetry": {"state": "dancing"}}, "state must be one of"),
        ({"label": 3}, "label must be a string"),
        ({"box_px": {"x": 600, "y": 0, "w": 100, "h": 10}}, "not inside"),
    ],
)
def test_bad_sample_lines_are_refused_with_the_field_named(
    change: dict[str, object], message: str
) -> None:
    obj = {**full_sample().to_json(), **change}
    with pytest.raises(ValueError, match=message):
        DatasetSample.from_json(obj)


def test_a_line_that_is_not_json_is_refused() -> None:
    with pytest.raises(ValueError, match="not a JSON line"):
        DatasetSample.from_json_line(b'{"index": 1')
    with pytest.raises(ValueError, match="JSON object"):
        DatasetSample.from_json_line(b"[1, 2]")


finite = st.floats(-1e6, 1e6, allow_nan=False)


@given(
    index=st.integers(1, 10**7),
    x=st.floats(0, 600),
    y=st.floats(0, 300),
    w=st.floats(0.5, 40),
    h=st.floats(0.5, 60),
    psr=finite,
    t=finite,
    label=st.text(min_size=1, max_size=30).filter(
        lambda s: s.strip() and "\n" not in s and "\r" not in s
    ),
    bearing=st.none() | finite,
)
def test_any_valid_sample_survives_a_json_line_round_trip(
    index: int, x: float, y: float, w: float, h: float, psr: float, t: float, label: str,
    bearing: float | None,
) -> None:  # fmt: skip
    sample = DatasetSample(
        index, 640, 360, BoxPx(x, y, w, h), psr, t, index, label, target_bearing_rad=bearing
    )
    assert DatasetSample.from_json_line(sample.to_json_line()) == sample
