"""The driver's session against the emulator's vehicle, joined by a fake link and
a fake clock: no sockets, no simulator (the vehicle's physical state is scripted)."""

from __future__ import annotations

import math

from sketchpilot.drone.api import DroneState
from sketchpilot.drone.mavlink import wire
from sketchpilot.drone.mavlink.events import (
    CommandAnswered,
    Event,
    LinkDown,
    VehicleFound,
    VideoAdvertised,
)
from sketchpilot.drone.mavlink.mapping import BodyVelocity
from sketchpilot.drone.mavlink.session import MavlinkSession
from sketchpilot.drone.mavlink.wire import MAV, Flavour
from sketchpilot.sim.emulate.mavlink.intent import Action, Intent, VehicleConfig
from sketchpilot.sim.emulate.mavlink.streams import Physical
from sketchpilot.sim.emulate.mavlink.vehicle import MavlinkVehicle

NAN = math.nan


class Pair:
    """A session and a vehicle; `step` moves time and carries every datagram across."""

    def __init__(self, flavour: Flavour, **config: object) -> None:
        self.now_s = 0.0
        self.vehicle = MavlinkVehicle(VehicleConfig(flavour=flavour, **config), 0.0)  # type: ignore[arg-type]
        self.session = MavlinkSession(0.0)
        self.physical = Physical()
        self.events: list[Event] = []
        self.intents: list[Intent] = []
        self.vehicle_silent = False

    def to_vehicle(self, datagram: bytes) -> None:
        for reply in self.vehicle.receive(datagram, self.now_s):
            self.events += self.session.receive(reply, self.now_s)

    def step(self, duration_s: float = 0.05) -> None:
        end = self.now_s + duration_s
        while self.now_s < end - 1e-9:
            self.now_s = round(self.now_s + 0.01, 6)
            out, intent = self.vehicle.poll(self.now_s, self.physical)
            self.intents.append(intent)
            if not self.vehicle_silent:
                for datagram in out:
                    self.events += self.session.receive(datagram, self.now_s)
            sent, events = self.session.poll(self.now_s)
            self.events += events
            for datagram in sent:
                self.to_vehicle(datagram)

    def command(self, command: int, *params: float, component: int = 1) -> CommandAnswered:
        self.events = []
        self.to_vehicle(self.session.command_long(command, params, self.now_s, component=component))
        answers = [e for e in self.events if isinstance(e, CommandAnswered)]
        assert len(answers) == 1, self.events
        return answers[0]

    def actions(self) -> list[Action]:
        return [a for i in self.intents for a in i.actions]


def test_the_session_locks_onto_the_autopilot_and_hears_its_flavour_and_video_port() -> None:
    for flavour in Flavour:
        pair = Pair(flavour, video_port=5601)
        pair.step(0.1)
        found = [e for e in pair.events if isinstance(e, VehicleFound)]
        assert found == [VehicleFound(1, flavour)]
        assert pair.session.camera_seen
        assert VideoAdvertised(5601, "udp://0.0.0.0:5601") in pair.events


def test_px4_arm_takeoff_offboard_and_land_fly_the_setpoints_with_acks() -> None:
    pair = Pair(Flavour.PX4)
    pair.step(0.1)
    assert pair.command(wire.CMD_NAV_TAKEOFF, *[NAN] * 7).result == wire.MAV_RESULT_DENIED
    assert "arm" in pair.command(wire.CMD_NAV_TAKEOFF, *[NAN] * 7).reason.lower()
    assert pair.command(wire.CMD_COMPONENT_ARM_DISARM, 1).accepted
    assert pair.command(wire.CMD_NAV_TAKEOFF, *[NAN] * 7).accepted
    pair.step(0.05)
    assert Action.TAKEOFF in pair.actions()
    assert pair.vehicle.mode_name == "AUTO.TAKEOFF"
    pair.physical = Physical(state=DroneState.HOVERING, altitude_m=0.5)
    pair.step(0.05)
    assert pair.intents[-1].velocity == BodyVelocity(down_m_s=-0.5)  # climbs to 1.5 m
    pair.physical = Physical(state=DroneState.HOVERING, altitude_m=1.5)
    pair.step(1.1)
    assert pair.vehicle.mode_name == "AUTO.LOITER"
    assert pair.session.landed_state == wire.LANDED_IN_AIR and pair.session.armed
    # OFFBOARD needs the stream first.
    offboard = (wire.CMD_DO_SET_MODE, 1, wire.Px4Main.OFFBOARD, 0)
    assert pair.command(*offboard).result == wire.MAV_RESULT_DENIED
    pair.session.streaming = True
    pair.session.set_velocity(BodyVelocity(forward_m_s=0.75, yaw_rate_rad_s=0.125), pair.now_s)
    pair.step(0.2)
    assert pair.command(*offboard).accepted
    pair.step(0.1)
    assert pair.intents[-1].velocity == BodyVelocity(forward_m_s=0.75, yaw_rate_rad_s=0.125)
    pair.step(1.0)
    assert pair.session.mode_name == "OFFBOARD"  # heard in the next heartbeat
    assert pair.command(wire.CMD_NAV_LAND, 0, 0, 0, NAN, NAN, NAN, NAN).accepted
    pair.step(0.05)
    assert Action.LAND in pair.actions() and pair.intents[-1].velocity is None
    pair.physical = Physical(state=DroneState.LANDED)
    pair.step(1.1)
    assert not pair.session.armed
    assert pair.session.telemetry(pair.now_s).state is DroneState.LANDED


def test_ardupilot_needs_guided_to_take_off_and_flies_body_velocity_in_guided() -> None:
    pair = Pair(Flavour.ARDUPILOT)
    pair.step(0.1)
    assert pair.command(wire.CMD_COMPONENT_ARM_DISARM, 1).accepted
    answer = pair.command(wire.CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 1.2)
    assert answer.result == wire.MAV_RESULT_DENIED and "GUIDED" in answer.reason
    assert pair.command(wire.CMD_DO_SET_MODE, 1, wire.CopterMode.GUIDED).accepted
    assert pair.command(wire.CMD_NAV_TAKEOFF, 0, 0, 0, NAN, NAN, NAN, 1.2).accepted
    pair.physical = Physical(state=DroneState.HOVERING, altitude_m=1.2)
    pair.session.streaming = True
    pair.session.set_velocity(BodyVelocity(right_m_s=-0.375), pair.now_s)
    pair.step(0.2)
    assert pair.intents[-1].velocity == BodyVelocity(right_m_s=-0.375)
    pair.step(1.0)
    assert pair.session.mode_name == "GUIDED"


def test_a_denied_arm_carries_the_vehicles_statustext_as_its_reason() -> None:
    pair = Pair(Flavour.PX4, arm_denied_reason="Preflight Fail: Compass not calibrated")
    pair.step(0.1)
    answer = pair.command(wire.CMD_COMPONENT_ARM_DISARM, 1)
    assert answer.result == wire.MAV_RESULT_DENIED
    assert answer.reason == "Preflight Fail: Compass not calibrated"
    assert "denied the arm/disarm command: Preflight Fail" in answer.describe()
    assert not pair.vehicle.armed


def test_px4_holds_when_offboard_setpoints_stop_and_ardupilot_stops_after_its_timeout() -> None:
    for flavour, mode, timeout_s in (
        (Flavour.PX4, (1, wire.Px4Main.OFFBOARD, 0), 1.0),
        (Flavour.ARDUPILOT, (1, wire.CopterMode.GUIDED), 3.0),
    ):
        pair = Pair(flavour)
        pair.step(0.1)
        pair.command(wire.CMD_COMPONENT_ARM_DISARM, 1)
        pair.physical = Physical(state=DroneState.HOVERING, altitude_m=1.5)
        pair.session.streaming = True
        pair.session.set_velocity(BodyVelocity(forward_m_s=0.5), pair.now_s)
        pair.step(0.1)
        assert pair.command(wire.CMD_DO_SET_MODE, *mode).accepted
        pair.step(0.1)
        assert pair.intents[-1].velocity == BodyVelocity(forward_m_s=0.5)
        pair.session.streaming = False  # the ground station falls silent
        pair.step(timeout_s - 0.3)
        assert pair.intents[-1].velocity is not None
        pair.step(0.5)
        assert pair.intents[-1].velocity is None
        if flavour is Flavour.PX4:
            assert pair.vehicle.mode_name == "AUTO.LOITER"


def test_a_command_not_refreshed_is_streamed_as_zero() -> None:
    pair = Pair(Flavour.PX4)
    pair.step(0.1)
    pair.session.set_velocity(BodyVelocity(forward_m_s=1.0), pair.now_s)
    assert pair.session.current_velocity(pair.now_s + 0.4) == BodyVelocity(forward_m_s=1.0)
    assert pair.session.current_velocity(pair.now_s + 0.6) == BodyVelocity()


def test_heartbeats_that_stop_bring_the_link_down_once() -> None:
    pair = Pair(Flavour.PX4)
    pair.step(1.5)
    assert pair.session.connected
    pair.vehicle_silent = True  # its last heartbeat went at 1.01 s
    pair.step(1.9)  # 2.39 s of silence
    assert not [e for e in pair.events if isinstance(e, LinkDown)]
    pair.step(1.0)
    downs = [e for e in pair.events if isinstance(e, LinkDown)]
    assert len(downs) == 1 and 2.5 <= downs[0].silent_s < 2.52
    assert pair.session.link_down


def test_an_unanswered_command_is_resent_then_reported_without_a_result() -> None:
    pair = Pair(Flavour.PX4)
    pair.step(0.1)
    pair.session.command_long(wire.CMD_NAV_LAND, (), pair.now_s)  # never delivered
    pair.vehicle_silent = True
    sent = 0
    events: list[Event] = []
    for k in range(1, 30):
        out, new = pair.session.poll(pair.now_s + 0.1 * k)
        sent += sum(
            1 for d in out if MAV.MAVLink(None).parse_buffer(d)[0].get_type() == "COMMAND_LONG"
        )
        events += new
    assert sent == 3  # the retries
    assert CommandAnswered(wire.CMD_NAV_LAND, None) in events


def test_a_cancelled_command_is_not_resent() -> None:
    pair = Pair(Flavour.PX4)
    pair.step(0.1)
    pair.session.command_long(wire.CMD_DO_SET_MODE, (1, 6, 0), pair.now_s)  # never delivered
    pair.session.cancel(wire.CMD_DO_SET_MODE)
    out, events = pair.session.poll(pair.now_s + 0.6)
    assert events == [] and all(len(d) < 30 for d in out)  # a heartbeat at most


def test_unsupported_commands_get_an_unsupported_ack_from_the_right_component() -> None:
    pair = Pair(Flavour.PX4)
    pair.step(0.1)
    assert pair.command(183, 1, 1500).result == wire.MAV_RESULT_UNSUPPORTED  # DO_SET_SERVO
    camera = wire.CAMERA_COMPONENT_ID
    answer = pair.command(wire.CMD_REQUEST_MESSAGE, 270, component=camera)
    assert answer.result == wire.MAV_RESULT_UNSUPPORTED
    assert pair.command(wire.CMD_REQUEST_MESSAGE, 269, component=camera).accepted
    assert pair.vehicle.counters.unsupported_commands == 1
    assert pair.vehicle.camera.unsupported == 1


def test_traffic_from_other_systems_and_broken_frames_is_counted_and_ignored() -> None:
    pair = Pair(Flavour.PX4)
    pair.step(0.1)
    other = wire.MavlinkCodec(7, 1)
    hb = MAV.MAVLink_heartbeat_message(2, wire.MAV_AUTOPILOT_PX4, 128, 0, 4, 3)
    before = pair.session.foreign_messages
    assert pair.session.receive(other.encode(hb), pair.now_s) == []
    assert pair.session.foreign_messages == before + 1
    assert pair.session.system_id == 1 and not pair.session.armed
    frame = bytearray(wire.MavlinkCodec(1, 1).encode(hb))
    frame[-1] ^= 0xFF
    assert pair.session.receive(bytes(frame), pair.now_s) == []
    assert pair.session.malformed_frames == 1
    # The vehicle ignores a command for system 9, and counts it.
    gcs = wire.MavlinkCodec(255, 190)
    arm = MAV.MAVLink_command_long_message(9, 1, 400, 0, 1, 0, 0, 0, 0, 0, 0)
    assert pair.vehicle.receive(gcs.encode(arm), pair.now_s) == []
    assert pair.vehicle.counters.foreign_messages == 1 and not pair.vehicle.armed
    assert pair.vehicle.receive(b"\xfd\x01garbage", pair.now_s) == []
    assert pair.vehicle.counters.malformed_frames == 1


def test_parameters_are_read_set_and_listed_and_missions_are_empty() -> None:
    pair = Pair(Flavour.PX4)
    gcs = wire.MavlinkCodec(255, 190)
    read = MAV.MAVLink_param_request_read_message(1, 1, b"MIS_TAKEOFF_ALT", -1)
    (reply,) = pair.vehicle.receive(gcs.encode(read), 0.0)
    value = MAV.MAVLink(None).parse_buffer(reply)[0]
    assert (wire.text_of(value.param_id), value.param_value) == ("MIS_TAKEOFF_ALT", 1.5)
    put = MAV.MAVLink_param_set_message(1, 1, b"MIS_TAKEOFF_ALT", 2.0, 9)
    (reply,) = pair.vehicle.receive(gcs.encode(put), 0.0)
    assert MAV.MAVLink(None).parse_buffer(reply)[0].param_value == 2.0
    assert pair.vehicle.params.takeoff_altitude_m(NAN) == 2.0
    listing = pair.vehicle.receive(gcs.encode(MAV.MAVLink_param_request_list_message(1, 1)), 0.0)
    assert len(listing) == 4
    missions = pair.vehicle.receive(
        gcs.encode(MAV.MAVLink_mission_request_list_message(1, 1, 0)), 0.0
    )
    assert MAV.MAVLink(None).parse_buffer(missions[0])[0].count == 0


def test_kill_disarms_at_once_and_the_session_reports_an_emergency() -> None:
    pair = Pair(Flavour.PX4)
    pair.step(0.1)
    pair.command(wire.CMD_COMPONENT_ARM_DISARM, 1)
    pair.physical = Physical(state=DroneState.HOVERING, altitude_m=1.5)
    pair.step(1.1)
    assert pair.command(wire.CMD_COMPONENT_ARM_DISARM, 0).result == wire.MAV_RESULT_DENIED
    pair.session.killed = True
    assert pair.command(wire.CMD_COMPONENT_ARM_DISARM, 0, wire.KILL_MAGIC).accepted
    pair.step(1.1)
    assert Action.KILL in pair.actions() and not pair.session.armed
    assert pair.session.telemetry(pair.now_s).state is DroneState.EMERGENCY


def test_telemetry_is_in_sketchpilots_frames() -> None:
    pair = Pair(Flavour.PX4)
    # Heading east (90 deg clockwise from north), moving east at 1 m/s, nose 0.1 rad up.
    pair.physical = Physical(
        state=DroneState.FLYING, ve_m_s=1.0, heading_rad=math.pi / 2, pitch_rad=0.1,
        altitude_m=1.25, battery_pct=80.0, roll_rad=0.05,
    )  # fmt: skip
    pair.step(1.1)
    t = pair.session.telemetry(pair.now_s)
    assert math.isclose(t.vx_m_s, 1.0, abs_tol=1e-6) and abs(t.vy_m_s) < 1e-6
    assert math.isclose(t.yaw_rad, 0.0, abs_tol=1e-6)  # REP-103: east is yaw 0
    assert math.isclose(t.pitch_rad, -0.1, abs_tol=1e-6) and math.isclose(
        t.roll_rad, 0.05, abs_tol=1e-6
    )
    assert t.altitude_m == 1.25 and t.battery_pct == 80.0
