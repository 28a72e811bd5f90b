from __future__ import annotations

import math
from pathlib import Path

import pytest

from sketchpilot.geometry import BoxPx, Pose
from sketchpilot.sim.truth import GroundTruth, ObjectTruth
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


def _pose_truth(t: float, x: float, y: float, z: float) -> GroundTruth:
    return GroundTruth(frame_id=int(t * 30), time_s=t, pose=Pose(x, y, z, 0.0), objects=())


def test_a_face_target_with_an_approach_wants_the_drone_on_that_side_of_the_object() -> None:
    study = parse_study(
        {
            "name": "t",
            "time_limit_s": 60,
            "targets": [
                {"kind": "face", "object": "fire_alarm", "hold_s": 0.0, "approach_deg": 180.0}
            ],
        }
    )
    centred = BoxPx.from_center(W / 2, H / 2, 40, 40)

    def seen_from(bearing_deg: float) -> GroundTruth:
        alarm = ObjectTruth(
            "fire_alarm", "fire alarm", centred, True, (4.0, 0.0, 2.2), 1.0,
            math.radians(bearing_deg),
        )  # fmt: skip
        return GroundTruth(0, 0.0, Pose(3.0, 0.0, 2.2, 0.0), (alarm,))

    # Bearing 90 deg (object to the north): the drone is south of it, 90 deg off.
    assert StudyJudge(study, (0, 0), (W, H)).update(seen_from(90.0)) is None
    # Bearing 0 (object due east of the drone): the drone is west of it, as asked.
    assert StudyJudge(study, (0, 0), (W, H)).update(seen_from(0.0)) is not None
    assert StudyJudge(study, (0, 0), (W, H)).update(seen_from(30.0)) is not None
    assert StudyJudge(study, (0, 0), (W, H)).update(seen_from(-40.0)) is None


def test_a_circuit_counts_take_off_waypoints_in_order_and_a_landing_at_the_spot() -> None:
    study = load_study("study1")
    assert [t.kind for t in study.targets] == [
        TargetKind.TAKEOFF, TargetKind.WAYPOINT, TargetKind.WAYPOINT, TargetKind.WAYPOINT,
        TargetKind.LAND,
    ]  # fmt: skip
    assert [c.name for c in study.conditions] == ["strokes", "strokes+box"]
    assert not study.condition("strokes").selection and study.condition("strokes+box").selection
    judge = StudyJudge(study, (-2.0, 0.0), (W, H))
    gates = [(t.x_m, t.y_m) for t in study.targets[1:4]]
    steps = [(-2.0, 0.0, 0.1), (-2.0, 0.0, 1.0), (-2.0, 0.0, 1.0)]  # on the pad, then up
    steps += [(-1.0, 1.7, 1.0)]  # the goal first: out of order, not counted
    steps += [(x, y, 1.0) for x, y in gates if x is not None and y is not None]
    steps += [(-1.0, 1.7, 0.1)] * 4  # down at the spot, held for a second
    names = []
    for i, (x, y, z) in enumerate(steps):
        event = judge.update(_pose_truth(i * 0.5, x, y, z))
        if event is not None:
            names.append(event.name)
    assert names == ["take off", "past the table", "round the cabinet", "goal", "landing"]
    assert judge.done


def test_conditions_are_checked_and_default_to_the_papers_sui_and_joystick() -> None:
    study = parse_study({"name": "x", "time_limit_s": 10, "collect": {"object": "b", "label": "b"}})
    assert [c.name for c in study.conditions] == ["sui", "joystick"]
    assert study.training_s == 300.0
    with pytest.raises(StudyError, match="no condition 'gamepad'"):
        study.condition("gamepad")
    base = {"name": "x", "time_limit_s": 10, "collect": {"object": "b", "label": "b"}}
    with pytest.raises(StudyError, match="repeats"):
        parse_study({**base, "conditions": [{"name": "a"}, {"name": "a"}]})
    with pytest.raises(StudyError, match="no selection"):
        parse_study(
            {**base, "conditions": [{"name": "j", "interface": "joystick", "selection": True}]}
        )
    with pytest.raises(StudyError, match="x_m and y_m"):
        parse_study({"name": "x", "time_limit_s": 10, "targets": [{"kind": "waypoint"}]})
