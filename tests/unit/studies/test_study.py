from __future__ import annotations

import math
from pathlib import Path

import pytest

from sketchpilot.geometry import BoxPx
from sketchpilot.sim.truth import GroundTruth, ObjectTruth, Pose
from sketchpilot.studies.study import (
    StudyError,
    StudyJudge,
    TargetKind,
    load_study,
    parse_study,
)

W, H = 640, 360


def truth(t: float, x: float, y: float, alarm_box: BoxPx | None, alarm_dist: float) -> GroundTruth:
    alarm = ObjectTruth(
        name="fire_alarm",
        label="fire alarm",
        box_px=alarm_box,
        visible=alarm_box is not None,
        position_m=(4.0, 0.0, 2.2),
        distance_m=alarm_dist,
        bearing_rad=0.0,
    )
    return GroundTruth(frame_id=int(t * 30), time_s=t, pose=Pose(x, y, 1.0, 0.0), objects=(alarm,))


def test_builtin_studies_load_with_their_targets() -> None:
    study2 = load_study("study2")
    assert [t.name for t in study2.targets] == ["fire_alarm", "ball", "start"]
    assert study2.targets[-1].kind is TargetKind.RETURN
    assert study2.time_limit_s == 180.0 and study2.end_on_crash
    study3 = load_study("study3")
    assert study3.collect is not None and study3.collect.object == "ball"


def test_unknown_study_and_bad_files_give_a_clear_error(tmp_path: Path) -> None:
    with pytest.raises(StudyError, match="study2, study3"):
        load_study("study9")
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\ntime_limit_s = -3\n[collect]\nobject='ball'\nlabel='b'\n")
    with pytest.raises(StudyError, match="time_limit_s"):
        load_study(str(bad))
    with pytest.raises(StudyError, match="object"):
        parse_study({"name": "x", "time_limit_s": 10, "targets": [{"kind": "face"}]})
    with pytest.raises(StudyError):
        parse_study({"name": "x", "time_limit_s": 10, "targets": [{"kind": "teleport"}]})


def test_a_face_target_needs_the_object_centred_at_the_right_distance_for_the_hold_time() -> None:
    study = parse_study(
        {
            "name": "t",
            "time_limit_s": 60,
            "targets": [{"kind": "face", "object": "fire_alarm", "hold_s": 0.5}],
        }
    )
    judge = StudyJudge(study, (0.0, 0.0), (W, H))
    centred = BoxPx.from_center(W / 2, H / 2, 40, 40)
    off_centre = BoxPx.from_center(W * 0.9, H / 2, 40, 40)
    assert judge.update(truth(0.0, 3, 0, centred, 3.0)) is None  # too far
    assert judge.update(truth(0.1, 3, 0, off_centre, 1.0)) is None  # not centred
    assert judge.update(truth(0.2, 3, 0, centred, 1.1)) is None  # starts holding
    assert judge.update(truth(0.5, 3, 0, centred, 1.1)) is None  # not held long enough
    event = judge.update(truth(0.75, 3, 0, centred, 1.1))
    assert event is not None and event.name == "fire_alarm" and math.isclose(event.time_s, 0.75)
    assert judge.done


def test_a_break_in_the_conditions_restarts_the_hold_and_return_uses_the_start_point() -> None:
    study = parse_study(
        {
            "name": "t",
            "time_limit_s": 60,
            "targets": [{"kind": "return", "radius_m": 0.5, "hold_s": 0.2}],
        }
    )
    judge = StudyJudge(study, (1.0, 2.0), (W, H))
    assert judge.update(truth(0.0, 1.2, 2.1, None, 9)) is None
    assert judge.update(truth(0.1, 3.0, 2.0, None, 9)) is None  # left the circle
    assert judge.update(truth(0.2, 1.1, 2.0, None, 9)) is None
    assert judge.update(truth(0.3, 1.1, 2.0, None, 9)) is None
    event = judge.update(truth(0.45, 1.0, 2.0, None, 9))
    assert event is not None and event.name == "start"
