"""What the AR.Drone driver session reports (events) and asks to send (`Outgoing`)."""

from __future__ import annotations

from dataclasses import dataclass

from sketchpilot.drone.api import DroneState
from sketchpilot.drone.ardrone.navdata import Navdata


@dataclass(frozen=True, slots=True)
class Connected:
    """The handshake is done: configured, trimmed, ready to take off."""

    time_s: float


@dataclass(frozen=True, slots=True)
class NavdataReceived:
    """A navdata datagram was accepted (checked, in sequence)."""

    navdata: Navdata
    time_s: float


@dataclass(frozen=True, slots=True)
class StateChanged:
    old: DroneState | None
    new: DroneState
    time_s: float


@dataclass(frozen=True, slots=True)
class ConfigFailed:
    """The drone never acknowledged a configuration key; the session went on without it."""

    key: str
    value: str


@dataclass(frozen=True, slots=True)
class BadNavdata:
    """A datagram on the navdata port was dropped as malformed."""

    reason: str


@dataclass(frozen=True, slots=True)
class LinkDown:
    """The link is lost: no navdata for `silence_s` seconds, or (during_connect) the
    handshake did not finish within the connect timeout; navdata_seen says whether any
    navdata came at all."""

    silence_s: float
    during_connect: bool
    navdata_seen: bool = False


Event = Connected | NavdataReceived | StateChanged | ConfigFailed | BadNavdata | LinkDown


@dataclass(frozen=True, slots=True)
class Outgoing:
    """Datagrams to send now: to the AT port and to the navdata port."""

    at: tuple[bytes, ...] = ()
    navdata: tuple[bytes, ...] = ()
