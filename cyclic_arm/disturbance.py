r"""Disturbances d(q̇, q, t) of equation (1): B q̈ + c + d = f.

A disturbance is a joint torque [N m] that *opposes* the actuators, as in (1). Time-only
disturbances are sampled for a whole interval at once (vectorised); state-dependent
ones are called at every simulation step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .checks import is_number, positive_number
from .errors import ConfigError

__all__ = ["CallableDisturbance", "Disturbance", "PeriodicTorque"]


class Disturbance:
    """Base class. Subclasses implement :meth:`torque`; time-only ones also :meth:`sample`."""

    time_only: bool = False

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """d(q̇, q, t) [N m]."""
        raise NotImplementedError

    def sample(self, t: np.ndarray) -> np.ndarray:
        """D at times ``t`` [s] for a time-only disturbance: array (len(t), n) [N m]."""
        raise NotImplementedError


@dataclass(frozen=True)
class PeriodicTorque(Disturbance):
    """d(t) = offset + amplitude ⊙ sin(2π t / period + phase), per joint.

    Args:
        amplitude: per-joint amplitude [N m].
        offset: per-joint constant part [N m].
        phase: per-joint phase [rad].
        period: [s]; ``None`` means the cycle period T (then it is rejected exactly).
    """

    amplitude: np.ndarray
    offset: np.ndarray
    phase: np.ndarray
    period: float | None = None
    time_only = True

    @classmethod
    def build(cls, n: int, amplitude=None, offset=None, phase=None, period=None) -> PeriodicTorque:
        """Validate and broadcast the parameters for n joints.

        Args:
            n: number of joints.
            amplitude: per-joint values, or one value for all [N m]; None is 0.
            offset: per-joint values, or one value for all [N m]; None is 0.
            phase: per-joint values, or one value for all [rad]; None is 0.
            period: [s], or None for the cycle period T.

        Raises:
            ConfigError: ``n`` not a positive integer, or a parameter that is not finite
                numbers (a string, a bool, a nested list), of the wrong length, or a period
                that is not a finite number > 0; the field names the parameter.
        """
        if isinstance(n, (bool, np.bool_)) or not isinstance(n, (int, np.integer)) or n < 1:
            raise ConfigError(f"must be a positive integer (the number of joints), got {n!r}", field="disturbance.n")
        vals = {
            key: _per_joint(val, int(n), key)
            for key, val in (("amplitude", amplitude), ("offset", offset), ("phase", phase))
        }
        if period is not None:
            period = positive_number(period, "disturbance.period", unit="s")
        return cls(vals["amplitude"], vals["offset"], vals["phase"], period)

    def with_period(self, period: float) -> PeriodicTorque:
        """The same disturbance with its period set (used to default it to T)."""
        return PeriodicTorque(self.amplitude, self.offset, self.phase, float(period))

    def sample(self, t: np.ndarray) -> np.ndarray:
        """d at times ``t`` [s]: array (len(t), n) [N m]."""
        if self.period is None:
            raise ConfigError("period not set; call with_period(T)", field="disturbance.period")
        arg = 2.0 * np.pi * np.asarray(t, float)[:, None] / self.period + self.phase
        return self.offset + self.amplitude * np.sin(arg)

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """d(t) [N m] (q and v are ignored)."""
        return self.sample(np.array([t]))[0]


def _per_joint(val, n: int, key: str) -> np.ndarray:
    """``val`` as n finite floats (one value is broadcast; None is zeros); ConfigError naming ``disturbance.key``."""
    fld = f"disturbance.{key}"
    if val is None:
        return np.zeros(n)
    # numpy would read True as 1.0 and the text "0.5" as 0.5; a parameter is numbers or nothing
    items = val if isinstance(val, (list, tuple, np.ndarray)) else [val]
    for x in np.asarray(items, dtype=object).ravel():
        if not is_number(x):
            raise ConfigError(f"must be numbers (one per joint), got {type(x).__name__} {x!r}", field=fld)
    try:
        arr = np.asarray(val, dtype=float)
    except (TypeError, ValueError):  # ragged nesting
        raise ConfigError(f"must be {n} numbers (one per joint), got {val!r}", field=fld) from None
    if arr.ndim == 0:
        arr = np.full(n, float(arr))
    if arr.shape != (n,):
        got = f"{arr.size}" if arr.ndim == 1 else f"an array of shape {arr.shape}"
        raise ConfigError(f"must have {n} entries (one per joint), got {got}", field=fld)
    if not np.all(np.isfinite(arr)):
        raise ConfigError("contains NaN or inf", field=fld)
    return arr


class CallableDisturbance(Disturbance):
    """A user function ``fn(t, q, v) -> (n,)`` [N m], called at every step.

    Args:
        fn: the disturbance d(q̇, q, t).
        time_only: set when ``fn`` ignores q and v, so it can be sampled per interval.
    """

    def __init__(self, fn: Callable[[float, np.ndarray, np.ndarray], np.ndarray], *, time_only: bool = False) -> None:
        self._fn = fn
        self.time_only = bool(time_only)

    def torque(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """fn(t, q, v) [N m]."""
        return np.asarray(self._fn(t, q, v), float)

    def sample(self, t: np.ndarray) -> np.ndarray:
        """fn at times ``t`` [s] for a time-only function: (len(t), n) [N m]."""
        return np.array([self.torque(float(s), None, None) for s in t])
