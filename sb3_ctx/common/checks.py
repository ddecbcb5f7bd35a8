"""Argument checks that raise one-line ``ValueError``s naming the argument, the rule and the value given."""

from __future__ import annotations

import math
from typing import Any


def check_int(name: str, value: Any, minimum: int, allow_none: bool = False) -> None:
    """
    :param name: The argument's name, as the error shows it.
    :param value: What was given; a Python integer (not a bool, not a numpy integer, which neither seeding nor
        JSON takes) at least ``minimum``.
    :param minimum: The smallest valid value.
    :param allow_none: Whether ``None`` is valid too.
    """
    if value is None and allow_none:
        return
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        none = " or None" if allow_none else ""
        raise ValueError(f"{name} must be an integer >= {minimum}{none}, got {value!r}")


def check_float(name: str, value: Any, low: float, high: float = math.inf, low_open: bool = False) -> None:
    """
    :param name: The argument's name, as the error shows it.
    :param value: What was given; a finite Python number (or a numpy float64, a float) in ``[low, high]``, or
        ``(low, high]``; not a bool.
    :param low: The lower bound.
    :param high: The upper bound (inclusive).
    :param low_open: Whether ``low`` itself is invalid.
    """
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    ok = ok and math.isfinite(value) and (value > low if low_open else value >= low) and value <= high
    if not ok:
        bound = f"{'>' if low_open else '>='} {low}" + ("" if high == math.inf else f" and <= {high}")
        raise ValueError(f"{name} must be a finite number {bound}, got {value!r}")


def check_settings(name: str, value: Any) -> None:
    """
    :param name: The argument's name, as the error shows it.
    :param value: What was given; ``None`` or a mapping whose keys are setting names (strings).
    """
    if value is not None and (not isinstance(value, dict) or not all(isinstance(key, str) for key in value)):
        raise ValueError(f"{name} must be None or a mapping of setting names to values, got {value!r}")
