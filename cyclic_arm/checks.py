"""The value checks every layer uses: each refuses a bad value with a :class:`ConfigError` naming its field.

One module on the ground floor, so that no room rewrites a check because the original sits
above it. Booleans are never numbers here (``True`` is an ``int`` to Python, never a count or
a length to us), strings are never numbers, and a number is finite unless it says otherwise.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .errors import ConfigError

__all__ = ["check_type", "count", "finite_vector", "is_number", "nonnegative_number", "number", "positive_number",
           "string"]

_REAL = (int, float, np.integer, np.floating)


def is_number(val: Any) -> bool:
    """Whether ``val`` is a real number (an int, a float or a numpy scalar), not a bool."""
    return isinstance(val, _REAL) and not isinstance(val, (bool, np.bool_))


def number(val: Any, fld: str, *, positive: bool = False, integer: bool = False) -> float:
    """A finite number (an int when ``integer``), > 0 when ``positive``; booleans and strings are refused."""
    if not is_number(val):
        raise ConfigError(f"must be a number, got {type(val).__name__} {val!r}", field=fld)
    if not math.isfinite(val):
        raise ConfigError(f"must be finite, got {val!r}", field=fld)
    if integer and int(val) != val:
        raise ConfigError(f"must be an integer, got {val!r}", field=fld)
    if positive and val <= 0:
        raise ConfigError(f"must be > 0, got {val!r}", field=fld)
    return int(val) if integer else float(val)


def _bound(val: Any, fld: str, unit: str, positive: bool) -> float:
    """``val`` as a finite float, > 0 when ``positive`` and >= 0 otherwise."""
    tag = f" [{unit}]" if unit else ""
    if not is_number(val):
        raise ConfigError(f"must be a number{tag}, got {type(val).__name__} {val!r}", field=fld)
    if not (math.isfinite(val) and (val > 0 if positive else val >= 0)):
        raise ConfigError(f"must be a finite number {'>' if positive else '>='} 0{tag}, got {val!r}", field=fld)
    return float(val)


def positive_number(val: Any, fld: str, *, unit: str = "") -> float:
    """``val`` as a finite float > 0; ConfigError naming ``fld`` for a string, a bool or a bad value.

    ``unit`` (e.g. ``"s"``) goes in the message.
    """
    return _bound(val, fld, unit, True)


def nonnegative_number(val: Any, fld: str, *, unit: str = "") -> float:
    """``val`` as a finite float >= 0; ConfigError naming ``fld`` for a string, a bool or a bad value.

    ``unit`` (e.g. ``"s"``) goes in the message.
    """
    return _bound(val, fld, unit, False)


def count(val: Any, fld: str, *, unit: str = "", minimum: int = 1, note: str = "") -> int:
    """An integer ≥ ``minimum`` (a float of integral value is taken).

    ``unit`` goes in the message, and ``note`` after it in parentheses (what the value is, or why
    the minimum).
    """
    ok = is_number(val) and math.isfinite(val) and int(val) == val and val >= minimum
    if not ok:
        kind = "a positive integer" if minimum == 1 else f"an integer >= {minimum}"
        raise ConfigError(f"must be {kind}{f' [{unit}]' if unit else ''}{f' ({note})' if note else ''}, got {val!r}",
                          field=fld)
    return int(val)


def string(val: Any, fld: str) -> str:
    """A non-empty string."""
    if not isinstance(val, str) or not val:
        raise ConfigError(f"must be a non-empty string, got {val!r}", field=fld)
    return val


def finite_vector(val: Any, n: int, fld: str, *, unit: str = "", items: str = "values") -> np.ndarray:
    """``val`` as a new float array of shape (n,) with finite entries.

    The message reads "must be {n} finite {items} [{unit}]" (``items`` e.g. ``"joint values"``).
    """
    what = f"{n} finite {items}{f' [{unit}]' if unit else ''}"
    if isinstance(val, (str, bytes)):
        raise ConfigError(f"must be {what}, got {type(val).__name__} {val!r}", field=fld)
    try:
        out = np.array(val, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"must be {what}, got {val!r}", field=fld) from None
    if out.shape != (n,):
        raise ConfigError(f"must be {what}, got shape {out.shape}", field=fld)
    if not np.all(np.isfinite(out)):
        raise ConfigError(f"must be {what}, got {out.tolist()}", field=fld)
    return out


def check_type(val: Any, kind: type | tuple[type, ...], fld: str, *, optional: bool = False) -> None:
    """Refuse ``val`` unless it is a ``kind`` (or None when ``optional``), naming ``fld``."""
    if optional and val is None:
        return
    if not isinstance(val, kind):
        names = " or ".join(k.__name__ for k in (kind if isinstance(kind, tuple) else (kind,)))
        raise ConfigError(f"must be a {names}{' or None' if optional else ''}, got {type(val).__name__}",
                          field=fld)
