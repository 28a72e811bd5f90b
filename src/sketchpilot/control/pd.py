"""The PD controller of the semi-autonomous mode.

Alabachi & Sukthankar (sec. "Semi-autonomous mode") feed the normalised centroid errors
to a PD controller with K_p = K_d = 0.25. Here the derivative is taken over the real
time between tracker frames (frames do not arrive at a fixed rate) and low-pass
filtered, so that the frame-to-frame jitter of a tracked box does not shake the drone.
The output is a command fraction clamped to [-1, 1].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from sketchpilot.geometry import wrap_angle_rad


def _check_finite(name: str, value: float) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{name} must be finite, got {value!r}")


@dataclass(frozen=True, slots=True)
class PdGains:
    """PD gains and the derivative filter; defaults K_p = K_d = 0.25 from the paper.

    kp: proportional gain (command fraction per unit of error), >= 0.
    kd: derivative gain (command fraction per unit of error per second), >= 0.
    derivative_cutoff_hz: corner frequency of the first-order low-pass filter on the
    derivative, > 0 (2 Hz passes the drone's own motion and stops 30 fps box jitter).
    max_gap_s: a longer gap between two updates (frames dropped, tracking resumed) makes
    the derivative restart from zero instead of jumping, > 0.

    Raises:
        ValueError: a value is not finite or out of its range.
    """

    kp: float = 0.25
    kd: float = 0.25
    derivative_cutoff_hz: float = 2.0
    max_gap_s: float = 0.5

    def __post_init__(self) -> None:
        for name in ("kp", "kd", "derivative_cutoff_hz", "max_gap_s"):
            _check_finite(f"PdGains.{name}", getattr(self, name))
        if self.kp < 0 or self.kd < 0:
            raise ValueError(f"PD gains must be >= 0, got kp={self.kp}, kd={self.kd}")
        if self.derivative_cutoff_hz <= 0:
            raise ValueError(f"derivative_cutoff_hz must be > 0, got {self.derivative_cutoff_hz}")
        if self.max_gap_s <= 0:
            raise ValueError(f"max_gap_s must be > 0, got {self.max_gap_s}")


class PdController:
    """u = clamp(kp * e + kd * lowpass(de/dt), -1, 1), one update per measurement.

    It holds only the previous error and the filtered derivative; `reset()` forgets both
    (use it when the target changes).
    """

    __slots__ = ("_derivative", "_gains", "_previous_error")

    def __init__(self, gains: PdGains | None = None) -> None:
        self._gains = gains if gains is not None else PdGains()
        self._previous_error: float | None = None
        self._derivative = 0.0

    @property
    def gains(self) -> PdGains:
        return self._gains

    @property
    def derivative(self) -> float:
        """The filtered derivative of the error, per second (0 before two updates)."""
        return self._derivative

    def reset(self) -> None:
        self._previous_error = None
        self._derivative = 0.0

    def update(self, error: float, dt_s: float) -> float:
        """Feed one error measured `dt_s` seconds after the previous one; returns u.

        error: dimensionless (the normalised centroid error, or any other). dt_s: > 0;
        ignored on the first update after construction or `reset()`.

        Raises:
            ValueError: error or dt_s is not finite, or dt_s <= 0.
        """
        _check_finite("error", error)
        _check_finite("dt_s", dt_s)
        if dt_s <= 0:
            raise ValueError(f"dt_s must be > 0, got {dt_s}")
        g = self._gains
        previous, self._previous_error = self._previous_error, float(error)
        if previous is None or dt_s > g.max_gap_s:
            self._derivative = 0.0
        else:
            raw = (error - previous) / dt_s
            # First-order low-pass, exact for a constant input over dt_s.
            tau_s = 1.0 / (2.0 * math.pi * g.derivative_cutoff_hz)
            alpha = 1.0 - math.exp(-dt_s / tau_s)
            self._derivative += alpha * (raw - self._derivative)
        u = g.kp * error + g.kd * self._derivative
        return -1.0 if u < -1.0 else 1.0 if u > 1.0 else u


class RateFilter:
    """The low-pass filtered rate of change of a measurement (an angle when `wrap`):
    `update(value, dt_s, max_gap_s, cutoff_hz)` per sample, 0 after a gap."""

    __slots__ = ("_last", "_wrap", "rate")

    def __init__(self, *, wrap: bool) -> None:
        self._wrap = wrap
        self._last: float | None = None
        self.rate = 0.0

    def update(self, value: float, dt_s: float, max_gap_s: float, cutoff_hz: float) -> float:
        last, self._last = self._last, value
        if last is None or dt_s <= 0 or dt_s > max_gap_s:
            self.rate = 0.0
            return 0.0
        step = wrap_angle_rad(value - last) if self._wrap else value - last
        alpha = 1.0 - math.exp(-dt_s * 2.0 * math.pi * cutoff_hz)
        self.rate += alpha * (step / dt_s - self.rate)
        return self.rate
