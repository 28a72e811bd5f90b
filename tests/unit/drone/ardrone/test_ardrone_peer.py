"""The drone side of the protocol, driven the way other AR.Drone clients drive it."""

from __future__ import annotations

import pytest

from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.drone.ardrone.at import Pcmd
from sketchpilot.drone.ardrone.navdata import ArdroneState, CtrlState, parse_navdata, split_time_s
from sketchpilot.drone.ardrone.peer import ArdronePeer, LinkState


def flying(now_s: float) -> Telemetry:
    return Telemetry(now_s, DroneState.FLYING, battery_pct=70.0, altitude_m=1.2, pitch_rad=0.1)


def test_node_ar_drone_style_traffic_takes_off_and_lands() -> None:
    peer = ArdronePeer(0.0)
    # node-ar-drone starts at sequence 0, omits the REF base bits, and sends the take-off
    # bit continuously.
    peer.receive_at(b"AT*CTRL=0,5,0\r", 0.0)
    peer.receive_at(b"AT*REF=1,0\rAT*PCMD=2,0,0,0,0,0\r", 0.03)
    peer.receive_at(b"AT*REF=3,512\rAT*PCMD=4,0,0,0,0,0\r", 0.06)
    peer.receive_at(b"AT*REF=5,512\rAT*PCMD=6,1,0,-1085485875,0,0\r", 0.09)
    intent = peer.poll(0.1)
    # The session's first REF (0) asks a landed drone to stay landed; then 512 rises.
    assert intent.takeoffs == 1
    assert intent.pcmd.progressive
    assert intent.pcmd.pitch == pytest.approx(-0.8)
    assert (intent.pcmd.roll, intent.pcmd.gaz, intent.pcmd.yaw) == (0.0, 0.0, 0.0)
    peer.receive_at(b"AT*REF=7,0\r", 0.12)
    assert peer.poll(0.13).landings == 1


def test_commands_with_old_sequence_numbers_are_ignored_and_one_resets() -> None:
    peer = ArdronePeer(0.0)
    peer.receive_at(b"AT*REF=10,290718208\r", 0.0)
    peer.receive_at(b"AT*REF=9,290717696\r", 0.01)  # older: ignored
    assert peer.ignored == 1
    assert peer.poll(0.02).landings == 0
    peer.receive_at(b"AT*REF=1,290717696\r", 0.03)  # 1 resets the counter
    assert peer.poll(0.04).landings == 1


def test_malformed_commands_are_ignored_and_the_rest_of_the_datagram_runs() -> None:
    peer = ArdronePeer(0.0)
    peer.receive_at(b"AT*PCMD=1,1,nonsense\rAT*REF=2,290718208\r\xff\xfe\r", 0.0)
    assert peer.malformed == 2
    assert peer.poll(0.01).takeoffs == 1


def test_config_sets_the_ack_bit_until_ctrl_5_clears_it() -> None:
    peer = ArdronePeer(0.0)
    telemetry = Telemetry(0.0, DroneState.LANDED, 90.0, 0.0)
    bootstrap = parse_navdata(peer.navdata(telemetry, 0.0))
    assert bootstrap.bootstrap and bootstrap.demo is None
    peer.receive_at(
        b'AT*CONFIG_IDS=1,"00000000","00000000","00000000"\r'
        b'AT*CONFIG=2,"general:navdata_demo","TRUE"\r',
        0.01,
    )
    nav = parse_navdata(peer.navdata(telemetry, 0.02))
    assert ArdroneState.COMMAND in nav.state and ArdroneState.NAVDATA_DEMO in nav.state
    assert nav.demo is not None and nav.demo.major is CtrlState.LANDED
    assert nav.option(16) is not None  # the default demo set: demo + vision_detect
    peer.receive_at(b"AT*CTRL=3,5,0\r", 0.03)
    assert ArdroneState.COMMAND not in parse_navdata(peer.navdata(telemetry, 0.04)).state


def test_configured_maxima_are_kept_and_bad_values_ignored() -> None:
    peer = ArdronePeer(0.0)
    peer.receive_at(b'AT*CONFIG=1,"control:euler_angle_max","0.35"\r', 0.0)
    peer.receive_at(b'AT*CONFIG=2,"control:control_vz_max","1500"\r', 0.0)
    peer.receive_at(b'AT*CONFIG=3,"control:control_yaw","banana"\r', 0.0)
    peer.receive_at(b'AT*CONFIG=4,"control:altitude_max","2500"\r', 0.0)
    peer.receive_at(b'AT*CONFIG=5,"control:euler_angle_max","2.0"\r', 0.0)
    assert peer.limits.euler_angle_max_rad == 0.35
    assert peer.limits.vz_max_m_s == 1.5
    assert peer.limits.yaw_rate_max_rad_s == 1.745
    assert peer.limits.altitude_max_m == 2.5
    assert b"control:altitude_max = 2500\n" in peer.config_text()


def test_silence_sets_the_watchdog_then_hovers_then_lands_once() -> None:
    peer = ArdronePeer(0.0, link_timeout_s=2.0, land_after_s=1.0)
    peer.receive_at(b"AT*REF=1,290718208\rAT*PCMD=2,1,0,-1090519040,0,0\r", 0.0)
    assert peer.poll(0.01).pcmd.progressive
    assert peer.link_state(0.1) is LinkState.WATCHDOG
    nav = parse_navdata(peer.navdata(flying(0.1), 0.1))
    assert ArdroneState.COM_WATCHDOG in nav.state and ArdroneState.COM_LOST not in nav.state
    lost = peer.poll(2.1)
    assert lost.link is LinkState.LOST and lost.pcmd == Pcmd.hover() and not lost.land_now
    assert ArdroneState.COM_LOST in parse_navdata(peer.navdata(flying(2.1), 2.1)).state
    landing = peer.poll(3.1)
    assert landing.land_now and landing.link is LinkState.LANDING
    assert not peer.poll(3.2).land_now
    # The pilot comes back: any command feeds the watchdog again.
    peer.receive_at(b"AT*COMWDG=3\r", 3.3)
    assert peer.link_state(3.31) is LinkState.OK


def test_a_pcmd_is_held_only_for_its_hold_time() -> None:
    peer = ArdronePeer(0.0, pcmd_hold_s=0.5)
    peer.receive_at(b"AT*PCMD=1,1,0,0,1056964608,0\r", 0.0)
    for t in (0.01, 0.02, 0.03, 0.04):
        peer.receive_at(f"AT*REF={int(t * 100) + 1},290718208\r".encode(), t)
    assert peer.poll(0.4).pcmd.gaz == 0.5
    peer.receive_at(b"AT*REF=10,290718208\r", 0.55)
    assert peer.poll(0.6).pcmd == Pcmd.hover()


def test_emergency_is_a_toggle_on_the_rising_edge_of_bit_8() -> None:
    peer = ArdronePeer(0.0)
    peer.receive_at(b"AT*REF=1,290717952\rAT*REF=2,290717952\rAT*REF=3,290717952\r", 0.0)
    assert peer.poll(0.01).emergency_toggles == 1
    peer.receive_at(b"AT*REF=4,290717696\rAT*REF=5,290717952\r", 0.02)
    assert peer.poll(0.03).emergency_toggles == 1


def test_navdata_reports_flight_state_in_the_drone_signs() -> None:
    peer = ArdronePeer(0.0)
    peer.receive_at(b'AT*CONFIG=1,"general:navdata_demo","TRUE"\r', 0.0)
    telemetry = Telemetry(0.0, DroneState.FLYING, 70.0, 1.2, pitch_rad=0.1, vy_m_s=0.5)
    nav = parse_navdata(peer.navdata(telemetry, 0.0))
    assert ArdroneState.FLY in nav.state
    assert nav.demo is not None
    assert nav.demo.major is CtrlState.FLYING
    assert nav.demo.theta_rad == pytest.approx(-0.1)  # nose down is negative theta
    assert nav.demo.vy_m_s == pytest.approx(-0.5)  # left is negative y
    assert nav.demo.altitude_m == pytest.approx(1.2)
    crashed = Telemetry(0.0, DroneState.CRASHED, 10.0, 0.0)
    bits = parse_navdata(peer.navdata(crashed, 0.0)).state
    assert ArdroneState.EMERGENCY in bits and ArdroneState.VBAT_LOW in bits
    assert parse_navdata(peer.navdata(crashed, 0.0)).sequence == 3


def test_navdata_demo_false_ends_bootstrap_with_every_option() -> None:
    peer = ArdronePeer(0.0)
    assert peer.bootstrap
    peer.receive_at(b'AT*CONFIG=1,"general:navdata_demo","FALSE"\r', 0.0)
    assert not peer.bootstrap and not peer.demo_mode
    nav = parse_navdata(peer.navdata(flying(1.5), 1.5))
    assert ArdroneState.NAVDATA_BOOTSTRAP not in nav.state
    assert ArdroneState.NAVDATA_DEMO not in nav.state
    assert [o.tag for o in nav.options] == list(range(28))
    assert nav.options[27].name == "zimmu_3000"
    for option in nav.options:
        option.fields()
    altitude = nav.option(10)
    assert altitude is not None and altitude.fields()["altitude_vision"] == 1200
    time_option = nav.option(1)
    assert time_option is not None
    assert split_time_s(time_option.fields()["time"]) == pytest.approx(1.5)  # type: ignore[arg-type]


def test_navdata_options_chooses_the_options_of_demo_mode() -> None:
    peer = ArdronePeer(0.0)
    mask = (1 << 0) | (1 << 2) | (1 << 10)
    peer.receive_at(b'AT*CONFIG=1,"general:navdata_demo","TRUE"\r', 0.0)
    peer.receive_at(f'AT*CONFIG=2,"general:navdata_options","{mask}"\r'.encode(), 0.0)
    nav = parse_navdata(peer.navdata(flying(0.0), 0.0))
    assert [o.tag for o in nav.options] == [0, 2, 10]
    raw = nav.option(2)
    assert raw is not None and raw.fields()["vbat_raw"] == 10500 + 20 * 70


def test_after_a_watchdog_landing_a_held_take_off_bit_does_not_take_off_again() -> None:
    peer = ArdronePeer(0.0, link_timeout_s=1.0, land_after_s=1.0)
    peer.receive_at(b"AT*REF=1,290718208\r", 0.0)
    assert peer.poll(0.1).takeoffs == 1
    assert peer.poll(2.1).land_now
    peer.receive_at(b"AT*REF=2,290718208\r", 3.0)  # the client is back, bit still held
    assert peer.poll(3.1).takeoffs == 0
    peer.receive_at(b"AT*REF=3,290717696\rAT*REF=4,290718208\r", 3.2)  # released, set
    assert peer.poll(3.3).takeoffs == 1


def test_a_client_may_change_the_link_watchdog() -> None:
    peer = ArdronePeer(0.0)
    peer.receive_at(b'AT*CONFIG=1,"general:com_watchdog","5"\r', 0.0)
    assert peer.link_state(3.0) is LinkState.WATCHDOG
    assert peer.link_state(5.5) is LinkState.LOST


def test_ctrl_4_asks_once_for_the_configuration_text() -> None:
    peer = ArdronePeer(0.0)
    assert not peer.pop_config_request()
    peer.receive_at(b"AT*CTRL=1,4,0\r", 0.0)
    assert peer.pop_config_request()
    assert not peer.pop_config_request()
    peer.receive_at(b"AT*CTRL=2,4,0\r", 0.1)
    assert peer.pop_config_request()
    peer.receive_at(b"AT*CTRL=2,4,0\r", 0.2)  # a repeated number is not executed
    assert not peer.pop_config_request()


def poll_for(peer: ArdronePeer, start_s: float, end_s: float) -> int:
    """Poll at the emulator's 50 Hz from start_s to end_s; the take-offs asked for."""
    takeoffs, t = 0, start_s
    while t < end_s:
        takeoffs += peer.poll(t).takeoffs
        t += 0.02
    return takeoffs


def test_a_client_holding_the_take_off_bit_from_its_first_ref_takes_off_an_idle_drone() -> None:
    peer = ArdronePeer(0.0, link_timeout_s=2.0, land_after_s=2.0)
    # Nobody connects for 10 s: longer than the watchdog's hover and landing times.
    assert poll_for(peer, 0.0, 10.0) == 0
    assert peer.link_state(10.0) is LinkState.WATCHDOG  # as in a real bootstrap packet
    peer.receive_at(b"AT*REF=0,512\rAT*PCMD=1,0,0,0,0,0\r", 10.0)  # node-ar-drone numbering
    peer.receive_at(b"AT*REF=2,512\rAT*PCMD=3,0,0,0,0,0\r", 10.03)
    assert poll_for(peer, 10.04, 10.2) == 1
    nav = parse_navdata(peer.navdata(flying(10.2), 10.2))
    assert ArdroneState.USER_FEEDBACK_START in nav.state


def test_a_client_already_sending_when_the_drone_boots_takes_off() -> None:
    peer = ArdronePeer(0.0)
    for i in range(20):  # the client was there first: its counter is far along
        peer.receive_at(f"AT*REF={500 + i},290718208\r".encode(), i * 0.03)
    assert poll_for(peer, 0.6, 0.7) == 1


def test_a_new_session_holding_the_bit_takes_off_after_a_watchdog_landing() -> None:
    peer = ArdronePeer(0.0, link_timeout_s=1.0, land_after_s=1.0)
    peer.receive_at(b"AT*REF=1,290718208\r", 0.0)
    assert peer.poll(0.1).takeoffs == 1
    assert peer.poll(2.1).land_now  # the client died; the watchdog lands the drone
    # A second client starts (its first command is numbered 1) and holds the bit.
    peer.receive_at(b"AT*REF=1,290718208\rAT*PCMD=2,0,0,0,0,0\r", 5.0)
    assert peer.poll(5.1).takeoffs == 1
    assert peer.sessions == 2


def test_a_new_session_that_sends_land_first_lands_a_flying_drone() -> None:
    peer = ArdronePeer(0.0)
    peer.receive_at(b"AT*REF=1,290718208\r", 0.0)
    assert peer.poll(0.1).takeoffs == 1
    peer.receive_at(b"AT*REF=1,290717696\r", 0.5)  # a new client, bit 9 clear
    assert peer.poll(0.6).landings == 1
