"""The WebSocket schema: round trips, and a clear InvalidMessage for every kind of bad input."""

from __future__ import annotations

import json

import pytest

from sketchpilot.control.autopilot import OrbitDirection
from sketchpilot.control.loop import CollectionStatus, TrackStatus
from sketchpilot.geometry import BoxPx
from sketchpilot.sketch import Pad
from sketchpilot.web.messages import (
    MAX_MESSAGE_BYTES,
    Action,
    ButtonMsg,
    ClientInfo,
    ClientMessage,
    CollectMsg,
    EventLevel,
    EventMsg,
    HelloMsg,
    InvalidMessage,
    OrbitMsg,
    OverlayMsg,
    PingMsg,
    PongMsg,
    SettingsMsg,
    SimPose,
    StateMsg,
    StrokeMsg,
    StrokePhase,
    TargetMsg,
    Toggle,
    encode,
    parse_client_message,
)

CLIENT_MESSAGES: list[ClientMessage] = [
    StrokeMsg(Pad.TRANSLATE, StrokePhase.START, ((0.5, 0.5),)),
    StrokeMsg(Pad.YAW, StrokePhase.MOVE, ((0.5, 0.5), (0.7, 0.52))),
    StrokeMsg(Pad.ALTITUDE, StrokePhase.END, ()),
    *(ButtonMsg(action) for action in Action),
    TargetMsg(box_px=BoxPx(10, 20, 30, 40)),
    TargetMsg(points_px=((1.0, 2.0), (30.0, 4.0), (12.5, 40.0))),
    SettingsMsg(speed_limit=0.25),
    SettingsMsg(name="Ada"),
    SettingsMsg(speed_limit=1.0, name="Grace"),
    PingMsg(1234.5),
    OrbitMsg(Toggle.START),
    OrbitMsg(Toggle.START, 20.0, OrbitDirection.LEFT, None),
    OrbitMsg(Toggle.STOP),
    CollectMsg(Toggle.START, "soccer ball"),
    CollectMsg(Toggle.START, "fire alarm", "alarm-1"),
    CollectMsg(Toggle.STOP),
]


@pytest.mark.parametrize("message", CLIENT_MESSAGES, ids=repr)
def test_every_client_message_survives_a_round_trip_through_json(message: ClientMessage) -> None:
    assert parse_client_message(encode(message)) == message


def test_server_messages_carry_their_type_and_units_in_field_names() -> None:
    you = ClientInfo("ab12", "Guest 1")
    track = TrackStatus(7, BoxPx(1, 2, 3, 4), 21.5, True)
    state = StateMsg(
        time_s=1.0,
        drone_state="flying",
        battery_pct=80.0,
        altitude_m=1.2,
        yaw_rad=0.5,
        velocity_m_s=(0.3, 0.0, -0.1),
        mode="TRACKING",
        pilot=you,
        client_count=3,
        track=track,
        target_box_px=BoxPx(1, 2, 3, 4),
        stopped=False,
        speed_limit=0.5,
        warnings=("target too close",),
        collection=CollectionStatus(True, 3, 1, "ball"),
        sim_pose=SimPose(1.0, 2.0, 1.5, 0.1),
        telemetry_age_ms=12.0,
        command=(0.0, 0.4, 0.0, 0.0),
        video_fps=30.0,
        video_latency_ms=6.5,
        video_viewers=2,
        loop_p99_ms=1.2,
    )
    obj = json.loads(encode(state))
    assert obj["type"] == "state"
    assert obj["pilot"] == {"client_id": "ab12", "name": "Guest 1"} and obj["client_count"] == 3
    assert obj["track"] == {
        "frame_id": 7,
        "box_px": [1.0, 2.0, 3.0, 4.0],
        "psr": 21.5,
        "ok": True,
        "held": False,
    }
    assert obj["collection"]["images_kept"] == 3
    assert obj["sim_pose"] == {"x_m": 1.0, "y_m": 2.0, "z_m": 1.5, "yaw_rad": 0.1}
    assert obj["command"] == [0.0, 0.4, 0.0, 0.0]
    assert obj["velocity_m_s"] == [0.3, 0.0, -0.1] and obj["yaw_rad"] == 0.5
    hello = json.loads(encode(HelloMsg(you, 640, 360, 30.0, 300.0, 1000.0)))
    assert hello["max_message_bytes"] == MAX_MESSAGE_BYTES and hello["you"]["name"] == "Guest 1"
    overlay = json.loads(encode(OverlayMsg(7, BoxPx(1, 2, 3, 4), 9.0, False)))
    assert overlay == {
        "type": "overlay",
        "frame_id": 7,
        "box_px": [1, 2, 3, 4],
        "psr": 9.0,
        "ok": False,
        "held": False,
    }
    event = json.loads(encode(EventMsg(EventLevel.WARNING, "pilot_busy", "Ada is piloting")))
    assert event == {
        "type": "event",
        "level": "warning",
        "code": "pilot_busy",
        "text": "Ada is piloting",
    }
    assert json.loads(encode(PongMsg(3.0))) == {"type": "pong", "t_ms": 3.0}


def test_a_circled_target_becomes_its_enclosing_box() -> None:
    target = TargetMsg(points_px=((10.0, 50.0), (40.0, 20.0), (25.0, 70.0), (5.0, 30.0)))
    assert target.enclosing_box() == BoxPx(5.0, 20.0, 35.0, 50.0)


def test_a_circled_target_on_one_line_is_refused() -> None:
    with pytest.raises(InvalidMessage, match="no width"):
        TargetMsg(points_px=((1.0, 5.0), (2.0, 5.0), (3.0, 5.0))).enclosing_box()


@pytest.mark.parametrize(
    ("text", "reason"),
    [
        ("", "not valid JSON"),
        ("null", "JSON object"),
        ('{"type": 3}', "unknown message type"),
        ('{"pad": "yaw"}', "unknown message type"),
        ('{"type": "stroke", "pad": "yaw", "phase": "start", "points": []}', "at least one point"),
        ('{"type": "stroke", "pad": "yaw", "phase": "hold", "points": [[0, 0]]}', "phase must be"),
        (
            '{"type": "stroke", "pad": "yaw", "phase": "move", "points": [[0, true]]}',
            "must be a number",
        ),
        (
            '{"type": "stroke", "pad": "yaw", "phase": "move", "points": [[0, 0, 0]]}',
            "must be \\[x, y\\]",
        ),
        ('{"type": "stroke", "pad": "yaw", "phase": "move", "points": "up"}', "list of"),
        ('{"type": "target"}', "exactly one"),
        ('{"type": "target", "box_px": [1, 2, 3]}', "x, y, w, h"),
        ('{"type": "target", "points_px": [[1, 2], [3, 4]]}', "at least 3"),
        ('{"type": "settings"}', "changes nothing"),
        ('{"type": "settings", "name": ""}', "printable"),
        ('{"type": "settings", "name": "a\\u0007b"}', "printable"),
        ('{"type": "settings", "name": 5}', "string"),
        ('{"type": "settings", "speed_limit": -0.5}', "between 0 and 1"),
        ('{"type": "ping", "t_ms": Infinity}', "between"),
        ('{"type": "button", "action": "land", "why": "because"}', "unknown field"),
        ('{"type": "orbit", "action": "go"}', "action must be"),
        ('{"type": "orbit", "action": "start", "speed_deg_s": 90}', "between 0 and 45"),
        ('{"type": "orbit", "action": "start", "speed_deg_s": 0}', "speed_deg_s"),
        ('{"type": "orbit", "action": "start", "direction": "up"}', "direction must be"),
        ('{"type": "orbit", "action": "start", "framing_frac": 0.9}', "framing_frac"),
        ('{"type": "orbit", "action": "start", "framing_frac": "big"}', "must be a number"),
        ('{"type": "orbit", "action": "start", "radius_m": 0.1}', "radius_m"),
        ('{"type": "collect", "action": "start"}', "give a label"),
        ('{"type": "collect", "action": "start", "label": "  "}', "give a label"),
        ('{"type": "collect", "action": "start", "label": 7}', "must be a string"),
        ("[" * 100_000, "too large"),
        ('{"a":' * 5000 + "1" + "}" * 5000, "nested too deeply"),
        ('{"type": "ping", "t_ms": ' + "1" * 5000 + "}", "too many digits"),
        (b'{"type": "\xff"}', "not valid JSON"),
    ],
)
def test_bad_input_raises_invalid_message_with_a_reason(text: str | bytes, reason: str) -> None:
    with pytest.raises(InvalidMessage, match=reason):
        parse_client_message(text)


def test_only_stop_land_and_emergency_are_safety_buttons() -> None:
    assert {a for a in Action if a.safety} == {Action.STOP, Action.LAND, Action.EMERGENCY}


def test_an_open_ended_orbit_has_no_angle() -> None:
    message = parse_client_message('{"type": "orbit", "action": "start", "angle_deg": null}')
    assert isinstance(message, OrbitMsg) and message.plan().angle_deg is None


def test_an_orbit_carries_its_framing_and_radius_to_the_plan() -> None:
    text = '{"type": "orbit", "action": "start", "framing_frac": 0.2, "radius_m": 1.1}'
    message = parse_client_message(text)
    assert isinstance(message, OrbitMsg)
    plan = message.plan()
    assert (plan.framing_frac, plan.radius_m, plan.frame) == (0.2, 1.1, True)
    default = parse_client_message('{"type": "orbit", "action": "start"}')
    assert isinstance(default, OrbitMsg)
    assert default.plan().framing_frac is None and default.plan().speed_deg_s == 8.0
