"""What a bad Wi-Fi link does to traffic, sans-I/O: loss, delay, jitter, reordering,
duplication and blackouts, from a seeded random generator.

`FaultModel.plan(now_s)` says when (if ever) each copy of one datagram or chunk is
delivered; the relays in `relay.py` do the sending. Nothing here reads a clock or
touches a socket, so a test can replay a link exactly from its seed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, slots=True)
class FaultProfile:
    """One direction of a link.

    loss: probability (0-1) that a datagram is dropped; on TCP, that a chunk is held
      for `tcp_retransmit_s` first (TCP resends, so nothing is lost, only late).
    delay_s: the one-way delay; jitter_s: a uniform spread added to it, +-jitter_s
      (each datagram draws its own, so datagrams may overtake each other).
    reorder: probability (0-1) that a datagram is held back `delay_s + jitter_s` more.
    duplicate: probability (0-1) that a datagram arrives twice (the copy `jitter_s` or
      1 ms later).
    tcp_retransmit_s: the extra delay of a "lost" TCP chunk (Linux's minimum
      retransmission timeout is 200 ms).
    """

    loss: float = 0.0
    delay_s: float = 0.0
    jitter_s: float = 0.0
    reorder: float = 0.0
    duplicate: float = 0.0
    tcp_retransmit_s: float = 0.2

    def __post_init__(self) -> None:
        for name in ("loss", "reorder", "duplicate"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 <= value <= 1.0):
                raise ValueError(f"{name} must be a probability in 0..1, got {value!r}")
        for name in ("delay_s", "jitter_s", "tcp_retransmit_s"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a non-negative number of seconds, got {value!r}")
        if self.jitter_s > self.delay_s:
            raise ValueError(
                f"jitter_s ({self.jitter_s}) must not exceed delay_s ({self.delay_s}): "
                "a datagram cannot arrive before it was sent"
            )

    @property
    def clean(self) -> bool:
        return self == FaultProfile(tcp_retransmit_s=self.tcp_retransmit_s)


CLEAN = FaultProfile()


@dataclass(frozen=True, slots=True)
class LinkFaults:
    """Both directions: `up` is client to drone (commands), `down` drone to client
    (telemetry, video)."""

    up: FaultProfile = CLEAN
    down: FaultProfile = CLEAN

    @classmethod
    def symmetric(cls, profile: FaultProfile) -> LinkFaults:
        return cls(profile, profile)

    @classmethod
    def wifi(cls, loss: float, delay_s: float = 0.0, jitter_s: float = 0.0) -> LinkFaults:
        """The same loss, delay and jitter each way (a congested radio channel)."""
        return cls.symmetric(FaultProfile(loss=loss, delay_s=delay_s, jitter_s=jitter_s))


@dataclass(slots=True)
class FaultCounts:
    """What one direction of a link did, for figures and assertions."""

    received: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0
    blacked_out: int = 0
    delivered: int = 0
    bytes_delivered: int = 0


class Blackout:
    """Every direction of a link goes silent until a time (shared by its relays)."""

    def __init__(self) -> None:
        self.until_s = -math.inf
        self.count = 0

    def start(self, now_s: float, duration_s: float) -> None:
        """Silence the link for `duration_s` seconds from `now_s` (extends a running one).

        Raises:
            ValueError: a negative or non-finite duration.
        """
        if not (math.isfinite(duration_s) and duration_s >= 0):
            raise ValueError(f"a blackout lasts a non-negative time, got {duration_s!r}")
        self.until_s = max(self.until_s, now_s + duration_s)
        self.count += 1

    def active(self, now_s: float) -> bool:
        return now_s < self.until_s


class FaultModel:
    """Draws the fate of each datagram (or TCP chunk) for one direction of a link."""

    def __init__(
        self, profile: FaultProfile, rng: np.random.Generator, blackout: Blackout | None = None
    ) -> None:
        self.profile = profile
        self._rng = rng
        self.blackout = blackout if blackout is not None else Blackout()
        self.counts = FaultCounts()
        self._tcp_last_s = -math.inf

    def set_profile(self, profile: FaultProfile) -> None:
        """Change the faults from now on (a bench steps through profiles)."""
        self.profile = profile

    def plan(self, now_s: float) -> tuple[float, ...]:
        """The delivery times of one datagram sent at `now_s`: () when it is lost, two
        times when it is duplicated."""
        p = self.profile
        self.counts.received += 1
        if self.blackout.active(now_s):
            self.counts.blacked_out += 1
            return ()
        if p.loss and self._rng.random() < p.loss:
            self.counts.dropped += 1
            return ()
        at_s = now_s + self._delay_s()
        if p.reorder and self._rng.random() < p.reorder:
            self.counts.reordered += 1
            at_s += p.delay_s + p.jitter_s
        times: tuple[float, ...] = (at_s,)
        if p.duplicate and self._rng.random() < p.duplicate:
            self.counts.duplicated += 1
            times = (at_s, at_s + max(p.jitter_s, 0.001))
        self.counts.delivered += len(times)
        return times

    def plan_stream(self, now_s: float) -> float:
        """The delivery time of one TCP chunk read at `now_s`, in order after the
        previous ones (TCP never reorders or loses bytes). During a blackout the chunk
        waits for its end, as TCP's resends would carry it then."""
        p = self.profile
        self.counts.received += 1
        start_s = now_s
        if self.blackout.active(now_s):
            self.counts.blacked_out += 1
            start_s = self.blackout.until_s
        at_s = start_s + self._delay_s()
        if p.loss and self._rng.random() < p.loss:
            self.counts.dropped += 1
            at_s += p.tcp_retransmit_s
        # Head-of-line blocking: a chunk never overtakes the one before it.
        at_s = max(at_s, self._tcp_last_s)
        self._tcp_last_s = at_s
        self.counts.delivered += 1
        return at_s

    def _delay_s(self) -> float:
        p = self.profile
        if not p.jitter_s:
            return p.delay_s
        return p.delay_s + float(self._rng.uniform(-p.jitter_s, p.jitter_s))
