r"""Disturbances d(q̇, q, t) of equation (1): B q̈ + c + d = f.

A disturbance is a joint torque [N m] that *opposes* the actuators, as in (1). Time-only
disturbances are sampled for a whole interval at once (vectorised); state-dependent
ones are called at every simulation step.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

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
        """Validate and broadcast the parameters for n joints."""
        vals = {}
        for key, val in (("amplitude", amplitude), ("offset", offset), ("phase", phase)):
            arr = np.zeros(n) if val is None else np.asarray(val, dtype=float)
            if arr.ndim == 0:
                arr = np.full(n, float(arr))
            if arr.shape != (n,):
                raise ConfigError(f"must have {n} entries (one per joint), got {arr.size}", field=f"disturbance.{key}")
            if not np.all(np.isfinite(arr)):
                raise ConfigError("contains NaN or inf", field=f"disturbance.{key}")
            vals[key] = arr
        if period is not None and not (np.isfinite(period) and period > 0):
            raise ConfigError(f"must be finite and > 0 s, got {period}", field="disturbance.period")
        return cls(vals["amplitude"], vals["offset"], vals["phase"], None if period is None else float(period))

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
