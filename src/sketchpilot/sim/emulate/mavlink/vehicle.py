"""The vehicle side of MAVLink, sans-I/O: a PX4 or ArduPilot Copter as ground stations
and SDKs see it.

`MavlinkVehicle.receive(datagram, now_s)` answers one datagram (COMMAND_ACKs,
PARAM_VALUEs, requested messages); `poll(now_s, physical)` advances the autopilot's
rules with the simulator's state and returns the telemetry due and an `Intent` for
the simulator (a take-off, landing or kill to do; a body velocity to fly, or hold).

The rules, as each autopilot has them (specs cited in the project's MAVLink notes):
- arming is refused with a STATUSTEXT reason when `arm_denied_reason` is set or the
  battery is low; a vehicle armed on the ground that does not take off within 10 s
  disarms itself (PX4 COM_DISARM_PRFLT), and it disarms on touchdown;
- NAV_TAKEOFF needs the vehicle armed (and, on ArduPilot, GUIDED); it climbs to
  MIS_TAKEOFF_ALT (PX4; param7 when given) or param7 (ArduPilot), then PX4 holds;
- NAV_LAND lands (AUTO.LAND / LAND); ARM_DISARM with 21196 kills;
- DO_SET_MODE changes mode; PX4 refuses OFFBOARD without a setpoint in the last 0.5 s;
- in OFFBOARD (PX4) or GUIDED (ArduPilot) body-frame velocity setpoints fly it; PX4
  falls back to Hold when they stop for COM_OF_LOSS_T (1 s); ArduPilot stops moving
  after GUID_TIMEOUT (3 s);
- other commands get an honest UNSUPPORTED; traffic for other systems is counted
  and ignored, undecodable frames are counted and dropped.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from sketchpilot.drone.api import DroneState
from sketchpilot.drone.mavlink import wire
from sketchpilot.drone.mavlink.mapping import BodyVelocity, ned_to_body_flu
from sketchpilot.drone.mavlink.wire import MAV, CopterMode, Flavour, Px4Main
from sketchpilot.sim.emulate.mavlink import streams
from sketchpilot.sim.emulate.mavlink.camera import CameraComponent, Schedule
from sketchpilot.sim.emulate.mavlink.intent import Action, Counters, Intent, VehicleConfig
from sketchpilot.sim.emulate.mavlink.params import ParamTable
from sketchpilot.sim.emulate.mavlink.streams import Physical

_SEVERITY_CRITICAL = 2
_SEVERITY_WARNING = 4
_SEVERITY_INFO = 6
_PREFLIGHT_DISARM_S = 10.0
_OFFBOARD_SETPOINT_S = 0.5
_CLIMB_M_S = 0.5
_LOW_BATTERY_PCT = 15.0


@dataclass(slots=True)
class _Setpoint:
    velocity: BodyVelocity
    frame: int
    time_s: float


class MavlinkVehicle:
    """One emulated vehicle and its camera (see the module docstring)."""

    def __init__(self, config: VehicleConfig, now_s: float) -> None:
        self.config = config
        self.flavour = config.flavour
        self._codec = wire.MavlinkCodec(config.system_id, wire.AUTOPILOT_COMPONENT_ID)
        self._start_s = now_s
        self.params = ParamTable(config.flavour, config.takeoff_altitude_m)
        self.armed = False
        # A failing pre-flight check: may be changed while running (for fault tests).
        self.arm_denied_reason = config.arm_denied_reason
        self.custom_mode = wire.PX4_HOLD if config.flavour is Flavour.PX4 else CopterMode.LOITER
        self.counters = Counters()
        self._armed_s = 0.0
        self._setpoint: _Setpoint | None = None
        self._actions: list[Action] = []
        self._target_altitude_m: float | None = None  # climbing after a take-off
        self._landing = False
        self._physical = Physical()
        self._outbox: list[bytes] = []
        self._schedule = Schedule()
        self.camera = CameraComponent(
            self._codec,
            video_port=config.video_port,
            size_px=config.camera_size_px,
            fps=config.camera_fps,
            hfov_deg=config.camera_hfov_deg,
        )

    # ---- state ---------------------------------------------------------------------

    @property
    def landed_state(self) -> int:
        state = self._physical.state
        if state in (DroneState.LANDED, DroneState.CRASHED, DroneState.EMERGENCY):
            return wire.LANDED_TAKEOFF if Action.TAKEOFF in self._actions else wire.LANDED_ON_GROUND
        if state is DroneState.TAKING_OFF or self._target_altitude_m is not None:
            return wire.LANDED_TAKEOFF
        if state is DroneState.LANDING or self._landing:
            return wire.LANDED_LANDING
        return wire.LANDED_IN_AIR

    @property
    def mode_name(self) -> str:
        return wire.mode_name(self.flavour, self.custom_mode)

    def _time_boot_ms(self, now_s: float) -> int:
        return round((now_s - self._start_s) * 1000) & 0xFFFFFFFF

    def _say(self, severity: int, text: str) -> None:
        self._outbox.append(self._codec.encode(streams.statustext(severity, text)))

    # ---- receiving -----------------------------------------------------------------

    def receive(self, datagram: bytes, now_s: float) -> list[bytes]:
        """Answers to one datagram, to be sent back to its sender."""
        decoded = self._codec.decode(datagram)
        self.counters.malformed_frames += decoded.bad_frames
        replies: list[bytes] = []
        for msg in decoded.messages:
            kind = msg.get_type()
            self.counters.by_type[kind] = self.counters.by_type.get(kind, 0) + 1
            if msg.get_srcSystem() == self.config.system_id:
                self.counters.foreign_messages += 1  # our own id from elsewhere
                continue
            target = getattr(msg, "target_system", 0)
            if target not in (0, self.config.system_id):
                self.counters.foreign_messages += 1
                continue
            handler = _HANDLERS.get(kind)
            if handler is not None:
                replies += handler(self, msg, now_s)
        return replies

    def _ack(self, msg: Any, result: int, component: int) -> bytes:
        ack = MAV.MAVLink_command_ack_message(
            msg.command, result, 0, 0, msg.get_srcSystem(), msg.get_srcComponent()
        )
        return self._codec.encode(ack, component_id=component)

    def _on_command(self, msg: Any, now_s: float) -> list[bytes]:
        component = msg.target_component
        params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6]
        params.append(msg.param7 if msg.get_type() == "COMMAND_LONG" else msg.z)
        if component == wire.CAMERA_COMPONENT_ID:
            return self.camera.command(msg, params[0], self._time_boot_ms(now_s))
        if component not in (0, wire.AUTOPILOT_COMPONENT_ID):
            self.counters.foreign_messages += 1
            return []
        self._outbox = []
        result, extra = self._command(msg.command, params, now_s)
        if result == wire.MAV_RESULT_UNSUPPORTED:
            self.counters.unsupported_commands += 1
        # STATUSTEXT first, as PX4 does: a ground station shows it beside the refusal.
        replies, self._outbox = self._outbox, []
        return [*replies, self._ack(msg, result, wire.AUTOPILOT_COMPONENT_ID), *extra]

    def _command(self, command: int, p: list[float], now_s: float) -> tuple[int, list[bytes]]:
        encode = self._codec.encode
        if command == wire.CMD_COMPONENT_ARM_DISARM:
            return self._arm_disarm(p[0] >= 0.5, p[1] == wire.KILL_MAGIC, now_s), []
        if command == wire.CMD_NAV_TAKEOFF:
            return self._takeoff(p[6]), []
        if command == wire.CMD_NAV_LAND:
            return self._land(), []
        if command == wire.CMD_DO_SET_MODE:
            return self._set_mode(p, now_s), []
        if command == wire.CMD_SET_MESSAGE_INTERVAL:
            return wire.MAV_RESULT_ACCEPTED, []
        if command == wire.CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return wire.MAV_RESULT_ACCEPTED, [encode(streams.autopilot_version(self.flavour))]
        if command == wire.CMD_REQUEST_MESSAGE:
            wanted = int(p[0]) if math.isfinite(p[0]) else -1
            if wanted == wire.MSG_AUTOPILOT_VERSION:
                return wire.MAV_RESULT_ACCEPTED, [encode(streams.autopilot_version(self.flavour))]
            if wanted == wire.MSG_HOME_POSITION:
                return wire.MAV_RESULT_ACCEPTED, [encode(streams.home_position())]
        return wire.MAV_RESULT_UNSUPPORTED, []

    def _arm_disarm(self, arm: bool, kill: bool, now_s: float) -> int:
        if kill:
            self._actions.append(Action.KILL)
            self.armed = False
            self._target_altitude_m = None
            self._say(_SEVERITY_CRITICAL, "Kill switch engaged: motors off")
            return wire.MAV_RESULT_ACCEPTED
        on_ground = self.landed_state == wire.LANDED_ON_GROUND
        if not arm:
            if not on_ground:
                self._say(_SEVERITY_CRITICAL, "Disarming denied: not landed")
                return wire.MAV_RESULT_DENIED
            self.armed = False
            return wire.MAV_RESULT_ACCEPTED
        if self.armed:
            return wire.MAV_RESULT_ACCEPTED
        reason = self.arm_denied_reason
        if reason is None and self._physical.battery_pct < _LOW_BATTERY_PCT:
            reason = "Preflight Fail: battery too low"
        if reason is None and self._physical.state is DroneState.CRASHED:
            reason = "Preflight Fail: vehicle crashed, reset it"
        if reason is not None:
            self._say(_SEVERITY_CRITICAL, reason)
            return wire.MAV_RESULT_DENIED
        self.armed = True
        self._armed_s = now_s
        self._say(_SEVERITY_INFO, "Armed by external command")
        return wire.MAV_RESULT_ACCEPTED

    def _takeoff(self, altitude_param: float) -> int:
        if not self.armed:
            self._say(_SEVERITY_CRITICAL, "Takeoff denied: arm the vehicle first")
            return wire.MAV_RESULT_DENIED
        if self.flavour is Flavour.ARDUPILOT and self.custom_mode != CopterMode.GUIDED:
            self._say(_SEVERITY_CRITICAL, "Takeoff denied: switch to GUIDED first")
            return wire.MAV_RESULT_DENIED
        if self.landed_state != wire.LANDED_ON_GROUND:
            return wire.MAV_RESULT_TEMPORARILY_REJECTED if self._landing else 0
        altitude = self.params.takeoff_altitude_m(altitude_param)
        self._target_altitude_m = altitude
        self._actions.append(Action.TAKEOFF)
        if self.flavour is Flavour.PX4:
            self.custom_mode = wire.PX4_TAKEOFF
        self._say(_SEVERITY_INFO, f"Taking off to {altitude:.1f} m")
        return wire.MAV_RESULT_ACCEPTED

    def _land(self) -> int:
        if self.landed_state == wire.LANDED_ON_GROUND and Action.TAKEOFF not in self._actions:
            return wire.MAV_RESULT_ACCEPTED  # already down
        self._target_altitude_m = None
        self._landing = True
        self._actions.append(Action.LAND)
        self.custom_mode = wire.PX4_LAND if self.flavour is Flavour.PX4 else CopterMode.LAND
        return wire.MAV_RESULT_ACCEPTED

    def _set_mode(self, p: list[float], now_s: float) -> int:
        if self.flavour is Flavour.ARDUPILOT:
            try:
                mode = CopterMode(int(p[1]))
            except (ValueError, OverflowError):
                self._say(_SEVERITY_WARNING, f"Flight mode {p[1]:g} is not available")
                return wire.MAV_RESULT_UNSUPPORTED
            if mode is CopterMode.LAND:
                return self._land()
            if mode is CopterMode.AUTO:
                self._say(_SEVERITY_WARNING, "AUTO: no mission")
                return wire.MAV_RESULT_DENIED
            if mode is CopterMode.RTL:
                self._say(_SEVERITY_WARNING, "RTL is not emulated: land instead")
                return wire.MAV_RESULT_UNSUPPORTED
            self.custom_mode = int(mode)
            return wire.MAV_RESULT_ACCEPTED
        main, sub = int(p[1]) if math.isfinite(p[1]) else 0, int(p[2]) if math.isfinite(p[2]) else 0
        wanted = wire.px4_custom_mode(main, sub)
        if wanted == wire.PX4_LAND:
            return self._land()
        if main == Px4Main.OFFBOARD:
            fresh = (
                self._setpoint is not None and now_s - self._setpoint.time_s <= _OFFBOARD_SETPOINT_S
            )
            if not fresh:
                self._say(_SEVERITY_CRITICAL, "Switching to Offboard denied: no setpoints")
                return wire.MAV_RESULT_DENIED
        elif wanted not in (wire.PX4_HOLD, wire.px4_custom_mode(Px4Main.POSCTL)):
            self._say(
                _SEVERITY_WARNING, f"Mode {wire.mode_name(self.flavour, wanted)} not available"
            )
            return wire.MAV_RESULT_UNSUPPORTED
        self.custom_mode = wanted
        self._target_altitude_m = None if main == Px4Main.OFFBOARD else self._target_altitude_m
        return wire.MAV_RESULT_ACCEPTED

    def _on_setpoint(self, msg: Any, now_s: float) -> list[bytes]:
        frame = msg.coordinate_frame
        if frame not in (
            wire.MAV_FRAME_BODY_NED,
            wire.MAV_FRAME_BODY_OFFSET_NED,
            wire.MAV_FRAME_LOCAL_NED,
        ):
            return []
        values = (msg.vx, msg.vy, msg.vz, msg.yaw_rate)
        if not all(math.isfinite(v) for v in values):
            return []
        vx, vy, vz, yaw_rate = values
        if msg.type_mask & 0x800:  # YAW_RATE ignored
            yaw_rate = 0.0
        if frame == wire.MAV_FRAME_LOCAL_NED:  # to body, with the current heading
            forward, left, _ = ned_to_body_flu(vx, vy, 0.0, self._physical.heading_rad)
            vx, vy = forward, -left
        self._setpoint = _Setpoint(BodyVelocity(vx, vy, vz, yaw_rate), frame, now_s)
        self.counters.setpoints += 1
        return []

    def _on_ground_station(self, msg: Any, now_s: float) -> list[bytes]:
        return [self._codec.encode(m) for m in self.params.answer(msg)]

    # ---- the autopilot's loop ------------------------------------------------------

    def poll(self, now_s: float, physical: Physical) -> tuple[list[bytes], Intent]:
        """Advance the rules to `now_s` with the simulator's state; the messages due (to
        every ground station) and what the simulator should do."""
        self._physical = physical
        self._outbox = []
        actions, self._actions = tuple(self._actions), []
        velocity = self._flight_rules(now_s, physical)
        return self._outbox + self._streams_due(now_s, physical), Intent(actions, velocity)

    def _flight_rules(self, now_s: float, p: Physical) -> BodyVelocity | None:
        on_ground = p.state in (DroneState.LANDED, DroneState.CRASHED, DroneState.EMERGENCY)
        if p.state is DroneState.CRASHED and self.armed:
            self.armed = False
            self._say(_SEVERITY_CRITICAL, "Crash detected: disarmed")
        if self._landing and on_ground:
            self._landing = False
            if self.armed:
                self.armed = False
                self._say(_SEVERITY_INFO, "Landing detected: disarmed")
        idle = self._target_altitude_m is None and not self._offboard()
        if self.armed and on_ground and idle and now_s - self._armed_s > _PREFLIGHT_DISARM_S:
            self.armed = False
            self._say(_SEVERITY_INFO, "Disarmed: no take-off within 10 s")
        if not self.armed or on_ground:
            if self.armed and self._offboard() and self._fresh(now_s, 1.0):
                assert self._setpoint is not None
                if self._setpoint.velocity.down_m_s < -0.2:  # a climb from the ground
                    self._actions_next_tick(Action.TAKEOFF)
            return None
        target = self._target_altitude_m
        if target is not None and p.state in (DroneState.HOVERING, DroneState.FLYING):
            if p.altitude_m >= target - 0.05:
                self._target_altitude_m = None
                if self.flavour is Flavour.PX4 and self.custom_mode == wire.PX4_TAKEOFF:
                    self.custom_mode = wire.PX4_HOLD
                return None
            return BodyVelocity(down_m_s=-_CLIMB_M_S)
        if target is not None or self._landing:
            return None
        if self.flavour is Flavour.PX4:
            if not self._offboard():
                return None
            if not self._fresh(now_s, self.params.value("COM_OF_LOSS_T")):
                self.custom_mode = wire.PX4_HOLD
                self._say(_SEVERITY_CRITICAL, "Offboard control lost: holding position")
                return None
        elif self.custom_mode != CopterMode.GUIDED or not self._fresh(
            now_s, self.params.value("GUID_TIMEOUT")
        ):
            return None
        assert self._setpoint is not None
        return self._setpoint.velocity

    def _actions_next_tick(self, action: Action) -> None:
        if action not in self._actions:
            self._actions.append(action)

    def _offboard(self) -> bool:
        return (
            self.flavour is Flavour.PX4
            and wire.px4_mode_of(self.custom_mode)[0] == Px4Main.OFFBOARD
        )

    def _fresh(self, now_s: float, max_age_s: float) -> bool:
        return self._setpoint is not None and now_s - self._setpoint.time_s <= max_age_s

    def _streams_due(self, now_s: float, p: Physical) -> list[bytes]:
        fast = 1.0 / self.config.telemetry_rate_hz
        boot_ms = self._time_boot_ms(now_s)
        table: list[tuple[str, float, Any]] = [
            ("heartbeat", 1.0, lambda: streams.heartbeat(
                self.flavour, self.armed, self.custom_mode, not self._on_ground())),
            ("sys_status", 0.5, lambda: streams.sys_status(p, self._armable())),
            ("extended", 0.5, lambda: streams.extended_sys_state(self.landed_state)),
            ("battery", 1.0, lambda: streams.battery_status(p)),
            ("gps", 1.0, lambda: streams.gps_raw(p, boot_ms * 1000)),
            ("home", 2.0, streams.home_position),
            ("attitude", fast, lambda: streams.attitude(p, boot_ms)),
            ("local", fast, lambda: streams.local_position(p, boot_ms)),
            ("global", fast, lambda: streams.global_position(p, boot_ms)),
        ]  # fmt: skip
        out = [
            self._codec.encode(build())
            for name, period_s, build in table
            if self._schedule.due(name, period_s, now_s)
        ]
        return out + self.camera.poll(now_s)

    def _on_ground(self) -> bool:
        return self.landed_state == wire.LANDED_ON_GROUND

    def _armable(self) -> bool:
        return self.arm_denied_reason is None and self._physical.battery_pct >= _LOW_BATTERY_PCT


_HANDLERS: dict[str, Any] = {
    "COMMAND_LONG": MavlinkVehicle._on_command,
    "COMMAND_INT": MavlinkVehicle._on_command,
    "SET_POSITION_TARGET_LOCAL_NED": MavlinkVehicle._on_setpoint,
    "PARAM_REQUEST_READ": MavlinkVehicle._on_ground_station,
    "PARAM_REQUEST_LIST": MavlinkVehicle._on_ground_station,
    "PARAM_SET": MavlinkVehicle._on_ground_station,
    "MISSION_REQUEST_LIST": MavlinkVehicle._on_ground_station,
}
