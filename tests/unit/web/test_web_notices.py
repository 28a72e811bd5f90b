"""What the page says about the drone itself: crashes, emergencies, battery, the link."""

from __future__ import annotations

from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.web.messages import EventLevel
from sketchpilot.web.notices import DroneNotices


def sample(state: DroneState, battery_pct: float = 80.0) -> Telemetry:
    return Telemetry(0.0, state, battery_pct, 1.0)


def test_a_crash_and_an_emergency_are_told_once_each_with_what_to_do() -> None:
    notices = DroneNotices(low_battery_pct=20.0)
    first = notices.on_telemetry(sample(DroneState.FLYING))
    assert first.state_changed and first.notices == ()
    crashed = notices.on_telemetry(sample(DroneState.CRASHED))
    assert crashed.state_changed and [n.code for n in crashed.notices] == ["crashed"]
    assert crashed.notices[0].level is EventLevel.ERROR and "Reset" in crashed.notices[0].text
    again = notices.on_telemetry(sample(DroneState.CRASHED))
    assert not again.state_changed and again.notices == ()
    emergency = notices.on_telemetry(sample(DroneState.EMERGENCY))
    assert [n.code for n in emergency.notices] == ["emergency"]


def test_a_low_battery_is_told_once_per_dip_below_the_threshold() -> None:
    notices = DroneNotices(low_battery_pct=20.0)
    codes = [
        [n.code for n in notices.on_telemetry(sample(DroneState.FLYING, pct)).notices]
        for pct in (25.0, 19.0, 18.0, 21.0, 15.0)
    ]
    assert codes == [[], ["low_battery"], [], [], ["low_battery"]]


def test_a_lost_link_is_told_and_stays_in_the_warnings() -> None:
    notices = DroneNotices(low_battery_pct=20.0)
    assert notices.link_warning is None
    told = notices.on_link_lost("no navdata for 2 s")
    assert told.code == "link_lost" and "no navdata" in told.text
    assert notices.link_warning == "Link lost: no navdata for 2 s"
