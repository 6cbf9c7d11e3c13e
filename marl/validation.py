"""Argument checks shared by every config: clear ValueErrors that name the field and the allowed range."""

from __future__ import annotations

import math


def check_number(name: str, value, low=-math.inf, high=math.inf, integer: bool = False, allow_inf: bool = False) -> None:
    """Raise ``ValueError("name: ...")`` unless ``value`` is a number (an int if ``integer``) in [low, high].

    Booleans are refused (``True`` is an int to Python, never a count or a rate to us);
    NaN always, infinity unless ``allow_inf``.
    """
    kind = "an integer" if integer else "a number"
    ok_type = isinstance(value, int) if integer else isinstance(value, (int, float))
    finite = ok_type and (math.isfinite(value) or (allow_inf and value == math.inf))
    if isinstance(value, bool) or not ok_type or not finite:
        raise ValueError(f"{name}: must be {kind} in [{low}, {high}], got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"{name}: must lie in [{low}, {high}], got {value!r}")
