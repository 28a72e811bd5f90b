"""What the ground-station session reports: frozen events, one per thing that happened."""

from __future__ import annotations

from dataclasses import dataclass

from sketchpilot.drone.api import Telemetry
from sketchpilot.drone.mavlink import wire
from sketchpilot.drone.mavlink.wire import Flavour


@dataclass(frozen=True, slots=True)
class VehicleFound:
    """The session locked onto a vehicle."""

    system_id: int
    flavour: Flavour


@dataclass(frozen=True, slots=True)
class CommandAnswered:
    """A COMMAND_ACK (or its absence) for a command we sent.

    result: MAV_RESULT, or None when no ACK came after every retry. reason: the
    vehicle's recent STATUSTEXT lines, joined, when the command was not accepted.
    """

    command: int
    result: int | None
    reason: str = ""

    @property
    def accepted(self) -> bool:
        return self.result == wire.MAV_RESULT_ACCEPTED

    def describe(self) -> str:
        name = wire.COMMAND_NAMES.get(self.command, f"command {self.command}")
        if self.result is None:
            return f"the vehicle did not answer the {name} command"
        text = f"the vehicle {wire.RESULT_NAMES.get(self.result, 'refused')} the {name} command"
        return f"{text}: {self.reason}" if self.reason else text


@dataclass(frozen=True, slots=True)
class StatusText:
    """A STATUSTEXT line from the vehicle (severity: MAV_SEVERITY, 0 = emergency)."""

    severity: int
    text: str


@dataclass(frozen=True, slots=True)
class VideoAdvertised:
    """The camera's stream: RTP/H.264 to this UDP port."""

    port: int
    uri: str


@dataclass(frozen=True, slots=True)
class LinkDown:
    """No autopilot HEARTBEAT for `silent_s` seconds."""

    silent_s: float


@dataclass(frozen=True, slots=True)
class TelemetryUpdated:
    telemetry: Telemetry


Event = VehicleFound | CommandAnswered | StatusText | VideoAdvertised | LinkDown | TelemetryUpdated
