"""Validation of configuration fields, shared by the parameter dataclasses."""

from __future__ import annotations

import math


def check_positive(name: str, value: object, unit: str = "") -> None:
    """Raise ValueError unless `value` is a finite number above zero.

    `name` is the field as the user knows it; `unit` (e.g. "seconds") is added to the
    message.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    if not (math.isfinite(value) and value > 0):
        what = f"a positive number of {unit}" if unit else "a positive number"
        raise ValueError(f"{name} must be {what}, got {value!r}")


def check_range(name: str, value: object, low: float, high: float) -> None:
    """Raise ValueError unless `value` is a finite number in [low, high]."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"{name} must be in [{low:g}, {high:g}], got {value:g}")
