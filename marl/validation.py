"""Argument checks shared by every config: clear ValueErrors that name the field and the allowed range."""

from __future__ import annotations

import math
import numbers

import numpy as np


def is_number(value, integer: bool = False) -> bool:
    """True for Python and numpy numbers (integers only if ``integer``), never for booleans."""
    if isinstance(value, (bool, np.bool_)):
        return False
    return isinstance(value, numbers.Integral if integer else numbers.Real)


def check_number(name: str, value, low=-math.inf, high=math.inf, integer: bool = False, allow_inf: bool = False) -> None:
    """Raise ``ValueError("name: ...")`` unless ``value`` is a number (an int if ``integer``) in [low, high].

    numpy numbers count as numbers; booleans are refused (``True`` is an int to
    Python, never a count or a rate to us); NaN always, infinity unless ``allow_inf``.
    """
    kind = "an integer" if integer else "a number"
    ok_type = is_number(value, integer)
    finite = ok_type and (math.isfinite(value) or (allow_inf and value == math.inf))
    if not ok_type or not finite:
        raise ValueError(f"{name}: must be {kind} in [{low}, {high}], got {value!r}")
    if not low <= value <= high:
        raise ValueError(f"{name}: must lie in [{low}, {high}], got {value!r}")


def check_integer_at_least(name: str, value, low: int) -> None:
    """Raise ``ValueError("name: must be an integer >= low, got ...")`` unless ``value`` is such an integer."""
    if not is_number(value, integer=True) or value < low:
        raise ValueError(f"{name}: must be an integer >= {low}, got {value!r}")


def check_seed(seed, name: str = "seed") -> int | None:
    """``None`` or a non-negative integer (what ``numpy.random.default_rng`` accepts), as an int."""
    if seed is None:
        return None
    if not is_number(seed, integer=True) or seed < 0:
        raise ValueError(f"{name}: must be None or an integer >= 0, got {seed!r}")
    return int(seed)


def check_finite_array(name: str, value, shape: tuple, what: str) -> None:
    """Raise unless ``value`` is an array-like of finite numbers with ``shape``."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        array = None
    if array is None or array.shape != shape or not np.all(np.isfinite(array)) or isinstance(value, bool):
        raise ValueError(f"{name}: must be {what}, got {value!r}")
