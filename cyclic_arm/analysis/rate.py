r"""Convergence rate per cycle, measured on a run's errors (reads Results only).

Definition. Let e_h be the max position error over the r points in cycle h
(:meth:`Results.max_errors`, column ``position``) [rad]. Keep the cycles h = 1…H before
e_h first falls below ``floor`` (default 1e-11 rad, the numerical floor of the
simulation: round-off in q and the quadrature of λ). The measured rate is the geometric
mean of the successive ratios e_{h+1}/e_h over those cycles,

    rate = (e_H / e_1)^{1/(H−1)},

which telescopes to the endpoints. It is the per-cycle contraction factor of the
position error: < 1 converges, ≥ 1 does not. It is NaN when fewer than two cycles lie
above the floor. A run that stops on a disturbance-induced plateau shows a rate close
to 1 over the plateau: use ``first``/``last`` to restrict the window.
"""

from __future__ import annotations

import numpy as np

from ..results import Results

__all__ = ["FLOOR", "convergence_rate", "error_rate"]

#: Numerical floor of the position error [rad]; cycles at or below it are excluded.
FLOOR = 1e-11


def error_rate(errors: np.ndarray, *, floor: float = FLOOR) -> float:
    """Geometric-mean ratio of successive values of ``errors`` before they reach ``floor``.

    Args:
        errors: per-cycle errors e_1, e_2, … (1-D) [rad].
        floor: values at or below this end the window [rad].

    Returns:
        The rate per cycle (NaN if fewer than two values lie above the floor; inf if the
        errors became non-finite).
    """
    e = np.asarray(errors, float).ravel()
    if e.size and not np.all(np.isfinite(e)):
        return float("inf")
    below = np.flatnonzero(e <= floor)
    end = int(below[0]) if below.size else e.size
    if end < 2:
        return float("nan")
    return float((e[end - 1] / e[0]) ** (1.0 / (end - 1)))


def convergence_rate(res: Results, *, floor: float = FLOOR, block: str = "position") -> float:
    """Measured convergence rate per cycle of a run (see the module docstring)."""
    if res.cycles == 0:
        return float("nan")
    return error_rate(res.errors[block].max(axis=1), floor=floor)
