"""What the page tells every user about the drone itself: crashes, emergencies, a low
battery, a lost link.

`DroneNotices` is pure: fed each telemetry sample (or the link's end), it returns the
`EventMsg`s to broadcast and whether the drone's state changed (the state message then
goes out at once). The hub pumps the drone's telemetry through it.
"""

from __future__ import annotations

from dataclasses import dataclass

from sketchpilot.drone.api import DroneState, Telemetry
from sketchpilot.web.messages import EventLevel, EventMsg

# What the users are told when the drone enters these states.
_STATE_NOTICES = {
    DroneState.CRASHED: "The drone crashed. Press Reset to put it back, ready to fly.",
    DroneState.EMERGENCY: "Emergency: the motors are off. Press Reset, then Take off.",
}


@dataclass(frozen=True, slots=True)
class Heard:
    """What one telemetry sample means for the page."""

    notices: tuple[EventMsg, ...] = ()
    state_changed: bool = False


class DroneNotices:
    """low_battery_pct: below this the users are told to land (once per dip below it)."""

    def __init__(self, low_battery_pct: float) -> None:
        self._low_battery_pct = low_battery_pct
        self._last_state: DroneState | None = None
        self._battery_warned = False
        self.link_warning: str | None = None

    def on_telemetry(self, telemetry: Telemetry) -> Heard:
        notices: list[EventMsg] = []
        changed = telemetry.state != self._last_state
        if changed:
            text = _STATE_NOTICES.get(telemetry.state)
            if text is not None:
                notices.append(EventMsg(EventLevel.ERROR, telemetry.state.value, text))
            self._last_state = telemetry.state
        low = telemetry.battery_pct < self._low_battery_pct
        if low and not self._battery_warned:
            notices.append(
                EventMsg(
                    EventLevel.WARNING,
                    "low_battery",
                    f"Battery at {telemetry.battery_pct:.0f}%: land soon.",
                )
            )
        self._battery_warned = low
        return Heard(tuple(notices), changed)

    def on_link_lost(self, reason: str) -> EventMsg:
        """The drone's link ended: the state's warnings say so from now on."""
        self.link_warning = f"Link lost: {reason}"
        return EventMsg(EventLevel.ERROR, "link_lost", f"Link to the drone lost: {reason}")
