"""The JSON form of the core types, shared by `samples.jsonl` and the flight logs.

Field names are the dataclass field names, units included, so a JSON line reads the
same as the Python object. Decoders validate what they read and raise `ValueError`
naming the field, never a `KeyError` or `TypeError` from deep inside.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import fields
from typing import Any

from sketchpilot.command import Command
from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.geometry import BoxPx, Pose
from sketchpilot.sim.truth import GroundTruth, ObjectTruth

JsonObject = dict[str, Any]

# Every Telemetry and Pose field but the state is a float (SI units in the name).
_TELEMETRY_FLOATS = tuple(f.name for f in fields(Telemetry) if f.name != "state")
_POSE_FLOATS = tuple(f.name for f in fields(Pose))


def require_mapping(value: object, what: str) -> Mapping[str, Any]:
    """`value` as a JSON object, or ValueError."""
    if not isinstance(value, Mapping):
        raise ValueError(f"{what} must be a JSON object, got {type(value).__name__}")
    return value


def get_float(obj: Mapping[str, Any], key: str, what: str) -> float:
    """A finite number field of a JSON object, or ValueError."""
    if key not in obj:
        raise ValueError(f"{what}: missing field {key!r}")
    value = obj[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{what}.{key} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{what}.{key} must be finite, got {value!r}")
    return float(value)


def get_optional_float(obj: Mapping[str, Any], key: str, what: str) -> float | None:
    return None if obj.get(key) is None else get_float(obj, key, what)


def get_int(obj: Mapping[str, Any], key: str, what: str) -> int:
    value = obj.get(key)
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValueError(f"{what}.{key} must be an integer, got {value!r}")
    return value


def get_str(obj: Mapping[str, Any], key: str, what: str) -> str:
    value = obj.get(key)
    if not isinstance(value, str):
        raise ValueError(f"{what}.{key} must be a string, got {value!r}")
    return value


def get_bool(obj: Mapping[str, Any], key: str, what: str) -> bool:
    value = obj.get(key)
    if not isinstance(value, bool):
        raise ValueError(f"{what}.{key} must be true or false, got {value!r}")
    return value


def box_to_json(box: BoxPx) -> JsonObject:
    return {"x": box.x, "y": box.y, "w": box.w, "h": box.h}


def box_from_json(value: object, what: str = "box_px") -> BoxPx:
    obj = require_mapping(value, what)
    return BoxPx(*(get_float(obj, k, what) for k in ("x", "y", "w", "h")))


def command_to_json(command: Command) -> JsonObject:
    return {
        "roll": command.roll,
        "pitch": command.pitch,
        "vz": command.vz,
        "yaw_rate": command.yaw_rate,
    }


def command_from_json(value: object, what: str = "command") -> Command:
    obj = require_mapping(value, what)
    return Command(*(get_float(obj, k, what) for k in ("roll", "pitch", "vz", "yaw_rate")))


def telemetry_to_json(telemetry: Telemetry) -> JsonObject:
    out: JsonObject = {name: getattr(telemetry, name) for name in _TELEMETRY_FLOATS}
    out["state"] = telemetry.state.value
    return out


def telemetry_from_json(value: object, what: str = "telemetry") -> Telemetry:
    obj = require_mapping(value, what)
    state_text = get_str(obj, "state", what)
    try:
        state = DroneState(state_text)
    except ValueError:
        names = ", ".join(s.value for s in DroneState)
        raise ValueError(f"{what}.state must be one of {names}, got {state_text!r}") from None
    floats = {name: get_float(obj, name, what) for name in _TELEMETRY_FLOATS}
    return Telemetry(state=state, **floats)


def pose_to_json(pose: Pose) -> JsonObject:
    return {name: getattr(pose, name) for name in _POSE_FLOATS}


def pose_from_json(value: object, what: str = "pose") -> Pose:
    obj = require_mapping(value, what)
    return Pose(**{name: get_float(obj, name, what) for name in _POSE_FLOATS})


def object_truth_to_json(obj: ObjectTruth) -> JsonObject:
    return {
        "name": obj.name,
        "label": obj.label,
        "box_px": None if obj.box_px is None else box_to_json(obj.box_px),
        "visible": obj.visible,
        "position_m": list(obj.position_m),
        "distance_m": obj.distance_m,
        "bearing_rad": obj.bearing_rad,
    }


def object_truth_from_json(value: object, what: str = "object") -> ObjectTruth:
    obj = require_mapping(value, what)
    position = obj.get("position_m")
    if not isinstance(position, list) or len(position) != 3:
        raise ValueError(f"{what}.position_m must be a list of 3 numbers, got {position!r}")
    xyz = {str(i): v for i, v in enumerate(position)}
    box = obj.get("box_px")
    return ObjectTruth(
        name=get_str(obj, "name", what),
        label=get_str(obj, "label", what),
        box_px=None if box is None else box_from_json(box, f"{what}.box_px"),
        visible=get_bool(obj, "visible", what),
        position_m=(
            get_float(xyz, "0", f"{what}.position_m"),
            get_float(xyz, "1", f"{what}.position_m"),
            get_float(xyz, "2", f"{what}.position_m"),
        ),
        distance_m=get_float(obj, "distance_m", what),
        bearing_rad=get_float(obj, "bearing_rad", what),
    )


def truth_to_json(truth: GroundTruth) -> JsonObject:
    return {
        "frame_id": truth.frame_id,
        "time_s": truth.time_s,
        "pose": pose_to_json(truth.pose),
        "objects": [object_truth_to_json(o) for o in truth.objects],
    }


def truth_from_json(value: object, what: str = "truth") -> GroundTruth:
    obj = require_mapping(value, what)
    objects = obj.get("objects")
    if not isinstance(objects, list):
        raise ValueError(f"{what}.objects must be a list, got {objects!r}")
    return GroundTruth(
        frame_id=get_int(obj, "frame_id", what),
        time_s=get_float(obj, "time_s", what),
        pose=pose_from_json(obj.get("pose"), f"{what}.pose"),
        objects=tuple(object_truth_from_json(o, f"{what}.objects[]") for o in objects),
    )
