"""The few parameters an emulated vehicle has, and its empty mission list: the ones
ground stations and SDKs ask for around take-off, speed and offboard control, as
REAL32 values.

PX4: MIS_TAKEOFF_ALT (m), RTL_RETURN_ALT (m), MPC_XY_CRUISE (m/s), COM_OF_LOSS_T (s).
ArduPilot Copter: PILOT_TKOFF_ALT (cm), RTL_ALT (cm), WPNAV_SPEED (cm/s),
GUID_TIMEOUT (s). Both also keep the offboard/guided timeout the vehicle rules read.
Defaults fit the simulator's room (3 m high).
"""

from __future__ import annotations

import math
from typing import Any

from sketchpilot.drone.mavlink import wire
from sketchpilot.drone.mavlink.wire import MAV, Flavour

MAV_PARAM_TYPE_REAL32 = 9


class ParamTable:
    """Named REAL32 parameters, in a fixed order (their PARAM_VALUE indices)."""

    def __init__(self, flavour: Flavour, takeoff_altitude_m: float) -> None:
        self.flavour = flavour
        if flavour is Flavour.PX4:
            self._values: dict[str, float] = {
                "MIS_TAKEOFF_ALT": takeoff_altitude_m,
                "RTL_RETURN_ALT": 2.0,
                "MPC_XY_CRUISE": 1.0,
                "COM_OF_LOSS_T": 1.0,
            }
        else:
            self._values = {
                "PILOT_TKOFF_ALT": takeoff_altitude_m * 100,
                "RTL_ALT": 200.0,
                "WPNAV_SPEED": 100.0,
                "GUID_TIMEOUT": 3.0,
            }
        self._names = list(self._values)

    def value(self, name: str) -> float:
        """A parameter's value. Raises KeyError for an unknown name."""
        return self._values[name]

    def takeoff_altitude_m(self, requested_m: float) -> float:
        """The take-off height for NAV_TAKEOFF's param7 (NaN or <= 0: the parameter),
        kept between 0.5 and 2.5 m (the room)."""
        if math.isfinite(requested_m) and requested_m > 0:
            altitude = requested_m
        elif self.flavour is Flavour.PX4:
            altitude = self._values["MIS_TAKEOFF_ALT"]
        else:
            altitude = self._values["PILOT_TKOFF_ALT"] / 100
        return min(2.5, max(0.5, altitude))

    def _message(self, name: str) -> object:
        return MAV.MAVLink_param_value_message(
            name.encode(),
            self._values[name],
            MAV_PARAM_TYPE_REAL32,
            len(self._names),
            self._names.index(name),
        )

    def read(self, name: str, index: int) -> list[object]:
        """PARAM_VALUE for PARAM_REQUEST_READ (by name, or by index when index >= 0);
        none for an unknown one, as an autopilot stays silent."""
        if index >= 0:
            return [self._message(self._names[index])] if index < len(self._names) else []
        return [self._message(name)] if name in self._values else []

    def all(self) -> list[object]:
        return [self._message(name) for name in self._names]

    def set(self, name: str, value: float) -> list[object]:
        """Set a known parameter to a positive finite value and echo it; anything else
        is ignored (and the current value echoed, when the name is known)."""
        if name not in self._values:
            return []
        if math.isfinite(value) and value > 0:
            self._values[name] = float(value)
        return [self._message(name)]

    def answer(self, msg: Any) -> list[object]:
        """The replies to PARAM_REQUEST_READ, PARAM_REQUEST_LIST, PARAM_SET and
        MISSION_REQUEST_LIST (no mission: MISSION_COUNT 0)."""
        kind = msg.get_type()
        if kind == "PARAM_REQUEST_READ":
            return self.read(wire.text_of(msg.param_id), msg.param_index)
        if kind == "PARAM_REQUEST_LIST":
            return self.all()
        if kind == "PARAM_SET":
            return self.set(wire.text_of(msg.param_id), msg.param_value)
        if kind == "MISSION_REQUEST_LIST":
            mission_type = getattr(msg, "mission_type", 0)
            return [
                MAV.MAVLink_mission_count_message(
                    msg.get_srcSystem(), msg.get_srcComponent(), 0, mission_type
                )
            ]
        return []
