"""The ground-station side of a MAVLink link, sans-I/O.

`MavlinkSession` is fed datagrams and the time, and returns events and datagrams to
send; it never touches a socket or a clock (`drone.py` does). It:

- locks onto the first autopilot that sends a HEARTBEAT from component 1 with a known
  autopilot (PX4 or ArduPilot: the `Flavour`), or on the configured system id, and
  ignores and counts every other system's traffic (`foreign_messages`);
- counts undecodable frames (`malformed_frames`) and drops them;
- sends its own HEARTBEAT at 1 Hz (PX4's data-link-loss check wants one);
- sends COMMAND_LONGs, resends one not acknowledged within `ack_timeout_s` up to
  `retries` times (MAVSDK's 0.5 s and 3), and reports each COMMAND_ACK, with the
  vehicle's newest STATUSTEXT lines as the reason when it is not accepted;
- streams the velocity setpoint (SET_POSITION_TARGET_LOCAL_NED, MAV_FRAME_BODY_NED,
  velocity + yaw rate) at `setpoint_rate_hz` (20 Hz) while streaming is on; a
  setpoint not refreshed within `command_timeout_s` becomes zero (hover);
- turns ATTITUDE, LOCAL_POSITION_NED, GLOBAL_POSITION_INT, SYS_STATUS, BATTERY_STATUS,
  EXTENDED_SYS_STATE and HEARTBEAT into `Telemetry`;
- reports the camera's VIDEO_STREAM_INFORMATION (the RTP/UDP port to listen on);
- declares the link lost when no autopilot HEARTBEAT came for `heartbeat_timeout_s`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from sketchpilot.checks import check_positive
from sketchpilot.drone.api import Telemetry
from sketchpilot.drone.mavlink import wire
from sketchpilot.drone.mavlink.events import (
    CommandAnswered,
    Event,
    LinkDown,
    StatusText,
    TelemetryUpdated,
    VehicleFound,
    VideoAdvertised,
)
from sketchpilot.drone.mavlink.mapping import BodyVelocity
from sketchpilot.drone.mavlink.report import VehicleReport
from sketchpilot.drone.mavlink.wire import MAV, Flavour

_STATUSTEXT_REASON_S = 2.0  # STATUSTEXT this recent explains a refusal
_GCS_HEARTBEAT_S = 1.0


@dataclass(frozen=True, slots=True)
class SessionConfig:
    """Timing and identity of the ground station's side.

    system_id: the vehicle to lock on (None: the first autopilot heard).
    heartbeat_timeout_s: silence after which the link is lost.
    ack_timeout_s, retries: how long to wait for a COMMAND_ACK, and resends.
    setpoint_rate_hz: velocity setpoints per second (PX4 needs > 2 Hz).
    command_timeout_s: a velocity not refreshed for this long is sent as zero.
    """

    system_id: int | None = None
    heartbeat_timeout_s: float = 2.5
    ack_timeout_s: float = 0.5
    retries: int = 3
    setpoint_rate_hz: float = 20.0
    command_timeout_s: float = 0.5

    def __post_init__(self) -> None:
        if self.system_id is not None and not 1 <= self.system_id <= 254:
            raise ValueError(f"system_id must be in 1..254, got {self.system_id}")
        for name in ("heartbeat_timeout_s", "ack_timeout_s", "setpoint_rate_hz"):
            check_positive(f"SessionConfig.{name}", getattr(self, name))
        check_positive("SessionConfig.command_timeout_s", self.command_timeout_s)
        if not 0 <= self.retries <= 10:
            raise ValueError(f"retries must be in 0..10, got {self.retries}")


@dataclass(slots=True)
class _Pending:
    component: int
    params: tuple[float, ...]
    sent_s: float
    tries: int = 1


class MavlinkSession:
    """One ground station's link to one vehicle (see the module docstring)."""

    def __init__(self, now_s: float, config: SessionConfig | None = None) -> None:
        self.config = config if config is not None else SessionConfig()
        self._codec = wire.MavlinkCodec(wire.GCS_SYSTEM_ID, wire.GCS_COMPONENT_ID)
        self._start_s = now_s
        self.system_id: int | None = None
        self.flavour: Flavour | None = None
        self.camera_seen = False
        self._last_heartbeat_s: float | None = None
        self._link_down = False
        self._vehicle = VehicleReport()
        self._pending: dict[int, _Pending] = {}
        self._velocity = BodyVelocity()
        self._velocity_s = -math.inf
        self.streaming = False
        self.killed = False
        self._next_heartbeat_s = now_s
        self._next_setpoint_s = now_s
        self.foreign_messages = 0
        self.messages = 0
        self.setpoints_sent = 0

    # ---- state ---------------------------------------------------------------------

    @property
    def malformed_frames(self) -> int:
        return self._codec.bad_frames

    @property
    def connected(self) -> bool:
        return self.system_id is not None and not self._link_down

    @property
    def link_down(self) -> bool:
        return self._link_down

    @property
    def armed(self) -> bool:
        return self._vehicle.armed

    @property
    def custom_mode(self) -> int:
        return self._vehicle.custom_mode

    @property
    def landed_state(self) -> int:
        return self._vehicle.landed_state

    @property
    def mode_name(self) -> str:
        return "unknown" if self.flavour is None else wire.mode_name(self.flavour, self.custom_mode)

    def telemetry(self, now_s: float) -> Telemetry:
        """The vehicle's state now, as sketchpilot's `Telemetry` (FLU body velocity)."""
        return self._vehicle.telemetry(now_s, killed=self.killed)

    # ---- sending -------------------------------------------------------------------

    def command_long(
        self,
        command: int,
        params: tuple[float, ...],
        now_s: float,
        *,
        component: int = wire.AUTOPILOT_COMPONENT_ID,
    ) -> bytes:
        """The COMMAND_LONG datagram; its ACK (or its absence) comes as `CommandAnswered`.

        params: up to 7 floats (NaN for "unset"). A command of the same id still waiting
        for its ACK is replaced.

        Raises:
            ValueError: more than 7 params. LookupError: no vehicle yet.
        """
        if self.system_id is None:
            raise LookupError("no vehicle has been heard yet")
        if len(params) > 7:
            raise ValueError(f"COMMAND_LONG takes 7 params, got {len(params)}")
        padded = tuple(float(p) for p in params) + (0.0,) * (7 - len(params))
        self._pending[command] = _Pending(component, padded, now_s)
        return self._encode_command(command, padded, component, confirmation=0)

    def cancel(self, command: int) -> None:
        """Stop resending `command` (no CommandAnswered will come for it): a mode change
        still unanswered when the pilot lands must not be resent after the landing."""
        self._pending.pop(command, None)

    def _encode_command(
        self, command: int, params: tuple[float, ...], component: int, confirmation: int
    ) -> bytes:
        assert self.system_id is not None
        msg = MAV.MAVLink_command_long_message(
            self.system_id, component, command, confirmation, *params
        )
        return self._codec.encode(msg)

    def set_velocity(self, velocity: BodyVelocity, now_s: float) -> bool:
        """The setpoint to stream from now on (it expires after command_timeout_s).

        A changed setpoint is due at once (as MAVSDK sends one on each change), and the
        20 Hz period restarts from it; returns True when poll() has it to send now.
        """
        changed = velocity != self.current_velocity(now_s)
        self._velocity = velocity
        self._velocity_s = now_s
        if changed and self.streaming:
            self._next_setpoint_s = now_s
        return changed and self.streaming

    def current_velocity(self, now_s: float) -> BodyVelocity:
        """The setpoint being streamed: the newest one, or zero once it has expired."""
        if now_s - self._velocity_s > self.config.command_timeout_s:
            return BodyVelocity()
        return self._velocity

    def setpoint(self, now_s: float) -> bytes:
        """One SET_POSITION_TARGET_LOCAL_NED datagram with the current setpoint."""
        assert self.system_id is not None
        v = self.current_velocity(now_s)
        msg = MAV.MAVLink_set_position_target_local_ned_message(
            round((now_s - self._start_s) * 1000) & 0xFFFFFFFF,
            self.system_id,
            wire.AUTOPILOT_COMPONENT_ID,
            wire.MAV_FRAME_BODY_NED,
            wire.VELOCITY_YAW_RATE_MASK,
            0.0,
            0.0,
            0.0,
            v.forward_m_s,
            v.right_m_s,
            v.down_m_s,
            0.0,
            0.0,
            0.0,
            0.0,
            v.yaw_rate_rad_s,
        )
        self.setpoints_sent += 1
        return self._codec.encode(msg)

    def poll(self, now_s: float) -> tuple[list[bytes], list[Event]]:
        """The periodic duties due by `now_s`: datagrams to send and events."""
        out: list[bytes] = []
        events: list[Event] = []
        if now_s >= self._next_heartbeat_s:
            self._next_heartbeat_s = max(self._next_heartbeat_s + _GCS_HEARTBEAT_S, now_s)
            msg = MAV.MAVLink_heartbeat_message(
                wire.MAV_TYPE_GCS, wire.MAV_AUTOPILOT_INVALID, 0, 0, wire.MAV_STATE_ACTIVE, 3
            )
            out.append(self._codec.encode(msg))
        if self.system_id is None:
            return out, events
        if self.streaming and now_s >= self._next_setpoint_s:
            period = 1.0 / self.config.setpoint_rate_hz
            self._next_setpoint_s = max(self._next_setpoint_s + period, now_s)
            out.append(self.setpoint(now_s))
        for command, pending in list(self._pending.items()):
            if now_s - pending.sent_s < self.config.ack_timeout_s:
                continue
            if pending.tries > self.config.retries:
                del self._pending[command]
                events.append(CommandAnswered(command, None))
                continue
            pending.tries += 1
            pending.sent_s = now_s
            # MAVLink's confirmation field counts the resends.
            out.append(
                self._encode_command(
                    command, pending.params, pending.component, min(pending.tries - 1, 255)
                )
            )
        last = self._last_heartbeat_s
        if last is not None and not self._link_down:
            silent = now_s - last
            if silent >= self.config.heartbeat_timeout_s:
                self._link_down = True
                events.append(LinkDown(silent))
        return out, events

    def next_deadline_s(self) -> float:
        """When `poll` next has something to do."""
        deadlines = [self._next_heartbeat_s]
        if self.streaming and self.system_id is not None:
            deadlines.append(self._next_setpoint_s)
        deadlines += [p.sent_s + self.config.ack_timeout_s for p in self._pending.values()]
        if self._last_heartbeat_s is not None and not self._link_down:
            deadlines.append(self._last_heartbeat_s + self.config.heartbeat_timeout_s)
        return min(deadlines)

    # ---- receiving -----------------------------------------------------------------

    def receive(self, datagram: bytes, now_s: float) -> list[Event]:
        """Events from one datagram (malformed frames and other systems: none)."""
        events: list[Event] = []
        for msg in self._codec.decode(datagram).messages:
            self.messages += 1
            events += self._on_message(msg, now_s)
        return events

    def _on_message(self, msg: Any, now_s: float) -> list[Event]:
        system, component, kind = msg.get_srcSystem(), msg.get_srcComponent(), msg.get_type()
        events: list[Event] = []
        if self.system_id is None:
            if kind != "HEARTBEAT" or not self._is_autopilot(msg, system, component):
                self.foreign_messages += 1
                return events
            self.system_id = system
            self.flavour = Flavour.from_autopilot(msg.autopilot)
            assert self.flavour is not None
            events.append(VehicleFound(system, self.flavour))
        elif system != self.system_id:
            self.foreign_messages += 1
            return events
        target = getattr(msg, "target_system", 0)
        if target not in (0, wire.GCS_SYSTEM_ID):
            self.foreign_messages += 1  # for another ground station
            return events
        if self._vehicle.update(msg):
            events.append(TelemetryUpdated(self.telemetry(now_s)))
        handler = _HANDLERS.get(kind)
        if handler is not None:
            events += handler(self, msg, component, now_s)
        return events

    def _is_autopilot(self, msg: Any, system: int, component: int) -> bool:
        wanted = self.config.system_id
        return (
            component == wire.AUTOPILOT_COMPONENT_ID
            and Flavour.from_autopilot(msg.autopilot) is not None
            and (wanted is None or system == wanted)
        )

    def _on_heartbeat(self, msg: Any, component: int, now_s: float) -> list[Event]:
        if component == wire.CAMERA_COMPONENT_ID or msg.type == wire.MAV_TYPE_CAMERA:
            self.camera_seen = True
            return []
        if component != wire.AUTOPILOT_COMPONENT_ID:
            return []
        v = self._vehicle
        v.armed = bool(msg.base_mode & wire.MAV_MODE_FLAG_SAFETY_ARMED)
        v.custom_mode = int(msg.custom_mode)
        self._last_heartbeat_s = now_s
        self._link_down = False
        return [TelemetryUpdated(self.telemetry(now_s))]

    def _on_ack(self, msg: Any, component: int, now_s: float) -> list[Event]:
        pending = self._pending.get(msg.command)
        if pending is None or pending.component not in (component, 0):
            return []  # a late duplicate, or for a command we did not send
        if msg.result == wire.MAV_RESULT_IN_PROGRESS:
            pending.sent_s = now_s  # still working on it: wait again
            return []
        del self._pending[msg.command]
        reason = ""
        if msg.result != wire.MAV_RESULT_ACCEPTED:
            recent = [t for s, t in self._vehicle.statustext if now_s - s <= _STATUSTEXT_REASON_S]
            reason = "; ".join(recent[-2:])
        return [CommandAnswered(int(msg.command), int(msg.result), reason)]

    def _on_statustext(self, msg: Any, component: int, now_s: float) -> list[Event]:
        text = wire.text_of(msg.text)
        self._vehicle.statustext.append((now_s, text))
        return [StatusText(int(msg.severity), text)]

    def _on_video(self, msg: Any, component: int, now_s: float) -> list[Event]:
        uri = wire.text_of(msg.uri)
        port = _udp_port(uri)
        return [] if port is None else [VideoAdvertised(port, uri)]


def _udp_port(uri: str) -> int | None:
    """The port of a `udp://HOST:PORT` stream uri (None for other kinds)."""
    if not uri.startswith("udp://"):
        return None
    _, _, port = uri[len("udp://") :].rpartition(":")
    port = port.split("/", 1)[0]
    return int(port) if port.isdigit() and 0 < int(port) < 65536 else None


_HANDLERS: dict[str, Any] = {
    "HEARTBEAT": MavlinkSession._on_heartbeat,
    "COMMAND_ACK": MavlinkSession._on_ack,
    "STATUSTEXT": MavlinkSession._on_statustext,
    "VIDEO_STREAM_INFORMATION": MavlinkSession._on_video,
}
