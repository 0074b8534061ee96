"""The task: a cycle of r equilibrium points reached at given times (Section 2).

The robot must be at q_k^d at the instants t_{h,k} = hT + δ_1 + … + δ_k; at t = hT it is
at q_r^d, the last point, from which interval 1 leads to q_1^d.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import ConfigError

__all__ = ["MAX_COORDINATE", "Cycle"]

#: The largest joint coordinate a point may have [rad or m]: a double resolves 1.2e-10 there,
#: beyond it the errors the cycle is judged by (1e-6 and below) drown in rounding.
MAX_COORDINATE = 1e6


@dataclass(frozen=True)
class Cycle:
    """A cycle {q_1^d, …, q_r^d} with interval durations {δ_1, …, δ_r}.

    Args:
        points: r×n array of equilibrium points [rad or m]; point k ends interval k.
        durations: r interval durations δ_k [s], each > 0.

    Raises:
        ConfigError: on wrong shapes, non-finite values or non-positive durations.
    """

    points: np.ndarray
    durations: np.ndarray

    def __post_init__(self) -> None:
        try:
            pts = np.array(self.points, dtype=float)
            dur = np.array(self.durations, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"points and durations must be numeric arrays ({exc})", field="cycle") from exc
        if pts.ndim == 1 and pts.size:
            pts = pts[:, None]
        if pts.ndim != 2 or pts.shape[0] < 1:
            raise ConfigError(
                f"points must be a non-empty list of joint vectors, got shape {pts.shape}",
                field="cycle.points",
            )
        if dur.ndim != 1 or dur.shape[0] != pts.shape[0]:
            raise ConfigError(
                f"durations must have one entry per point ({pts.shape[0]}), got shape {dur.shape}",
                field="cycle.durations",
            )
        if not np.all(np.isfinite(pts)):
            raise ConfigError("points contain NaN or inf", field="cycle.points")
        big = np.argwhere(np.abs(pts) > MAX_COORDINATE)
        if big.size:
            k, j = (int(i) for i in big[0])
            raise ConfigError(
                f"point {k + 1} joint {j + 1} = {pts[k, j]:.6g} is beyond ±{MAX_COORDINATE:g} rad (or m), where a "
                f"double resolves only {np.spacing(pts[k, j]):.2g}: give the coordinate itself, not whole turns",
                field="cycle.points",
            )
        if not np.all(np.isfinite(dur)) or np.any(dur <= 0):
            raise ConfigError(f"durations must be finite and > 0 s, got {dur.tolist()}", field="cycle.durations")
        pts.setflags(write=False)
        dur.setflags(write=False)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "durations", dur)

    @property
    def r(self) -> int:
        """Number of points in the cycle."""
        return int(self.points.shape[0])

    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.points.shape[1])

    @property
    def period(self) -> float:
        """Cycle period T = Σ δ_k [s]."""
        return float(self.durations.sum())

    @property
    def ends(self) -> np.ndarray:
        """Interval end times within a cycle, t_k − hT = δ_1 + … + δ_k [s]."""
        return np.cumsum(self.durations)

    def check_limits(self, lower: np.ndarray, upper: np.ndarray, *, field: str = "cycle.points") -> None:
        """Refuse points outside [lower, upper] (joint position limits) or of the wrong size."""
        lower = np.asarray(lower, float)
        if self.n != lower.shape[0]:
            raise ConfigError(
                f"each point must have {lower.shape[0]} joint values, got {self.n}", field=field
            )
        for k, p in enumerate(self.points):
            bad = np.flatnonzero((p < lower) | (p > upper))
            if bad.size:
                j = int(bad[0])
                raise ConfigError(
                    f"point {k + 1} joint {j + 1} = {p[j]:.6g} is outside the joint limits "
                    f"[{lower[j]:.6g}, {upper[j]:.6g}]",
                    field=field,
                )
