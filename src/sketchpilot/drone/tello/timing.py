"""`TelloSessionConfig`: the timing of a Tello client's command channel (`session.py`),
and when a deadline has come (`due`)."""

from __future__ import annotations

from dataclasses import dataclass

from sketchpilot.checks import check_positive
from sketchpilot.drone.tello.commands import TelloCommand, Verb

# Times that differ by less than this are the same time (float sums of ticks).
_TIME_EPSILON_S = 1e-6


def due(deadline_s: float, now_s: float) -> bool:
    """True when `deadline_s` has come; the same test `next_deadline_s` callers use."""
    return now_s >= deadline_s - _TIME_EPSILON_S


@dataclass(frozen=True, slots=True)
class TelloSessionConfig:
    """Timing of the command channel; defaults from the SDK guide and DJITelloPy.

    Raises:
        ValueError: a time is not positive, attempts < 1, or the keep-alive interval is
            not shorter than the drone's 15 s auto-land time.
    """

    reply_timeout_s: float = 7.0
    takeoff_timeout_s: float = 20.0
    attempts: int = 3
    rc_max_rate_hz: float = 100.0
    rc_resend_interval_s: float = 0.1
    rc_expiry_s: float = 0.5
    keepalive_interval_s: float = 5.0
    link_timeout_s: float = 2.0
    emergency_quiet_s: float = 0.5

    def __post_init__(self) -> None:
        for name in (
            "reply_timeout_s",
            "takeoff_timeout_s",
            "rc_max_rate_hz",
            "rc_resend_interval_s",
            "rc_expiry_s",
            "keepalive_interval_s",
            "link_timeout_s",
            "emergency_quiet_s",
        ):
            check_positive(name, getattr(self, name), "seconds")
        if isinstance(self.attempts, bool) or not isinstance(self.attempts, int):
            raise ValueError(f"attempts must be an integer, got {self.attempts!r}")
        if self.attempts < 1:
            raise ValueError(f"attempts must be at least 1, got {self.attempts}")
        if self.keepalive_interval_s >= 15.0:
            raise ValueError(
                "keepalive_interval_s must be under the Tello's 15 s auto-land time, "
                f"got {self.keepalive_interval_s}"
            )

    def timeout_s(self, command: TelloCommand) -> float:
        return self.takeoff_timeout_s if command.verb is Verb.TAKEOFF else self.reply_timeout_s
