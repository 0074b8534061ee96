"""Figures of a run: convergence curves and one cycle's signals.

They are drawn on :class:`matplotlib.figure.Figure` objects, never through pyplot, so that
importing this module leaves the user's backend alone.

Reads :class:`~cyclic_arm.results.Results` only. Used by ``cyclic-arm run --plots`` and
``cyclic-arm paper``.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.text import Text

from ..errors import ConfigError
from ..io import atomic_write_bytes
from ..results import Results

__all__ = ["POINT_MARKERS", "plain_text", "plot_convergence", "plot_cycle_signal", "write_png"]

#: Markers of points 1, 2, 3 as in the paper's Figures 6–8 (then cycling).
POINT_MARKERS = ("*", "x", "o", "s", "^", "v", "d", "+")


def plot_convergence(
    values: np.ndarray,
    path: str | Path,
    *,
    ylabel: str,
    title: str = "",
) -> Path:
    """Semilog plot of a (cycles, r) array of per-point errors against the cycle number.

    Args:
        values: errors per cycle (rows) and point (columns); non-positive values are
            clipped to the smallest positive float so they remain visible.
        path: PNG file to write (atomically: a link planted there is replaced, never followed).
        ylabel: label of the y axis, with its unit.
        title: figure title.
    """
    values = np.asarray(values, float)
    if values.ndim != 2 or values.shape[0] == 0:
        raise ConfigError(f"need a non-empty (cycles, r) array, got shape {values.shape}", field="plots")
    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    cyc = np.arange(1, values.shape[0] + 1)
    for k in range(values.shape[1]):
        ax.semilogy(cyc, np.maximum(values[:, k], np.finfo(float).tiny), linestyle="-", linewidth=0.6,
                    marker=POINT_MARKERS[k % len(POINT_MARKERS)], label=f"point {k + 1}")
    ax.set_xlabel("cycle")
    ax.xaxis.get_major_locator().set_params(integer=True)
    ax.grid(True, which="both", alpha=0.3)
    return _finish(fig, ax, path, ylabel, title)


def plot_cycle_signal(
    res: Results,
    cycle: int,
    signal: str,
    path: str | Path,
    *,
    title: str = "",
) -> Path:
    """Joint positions, velocities or torques during one cycle, interval ends marked.

    Args:
        res: a run recorded with a trajectory.
        cycle: 1-based cycle number.
        signal: ``"q"`` [rad], ``"v"`` [rad/s] or ``"tau"`` [N m].
        path: PNG file to write (atomically: a link planted there is replaced, never followed).
        title: figure title.
    """
    if res.trajectory is None:
        raise ConfigError("the run has no recorded trajectory (record=True)", field="plots")
    if signal not in ("q", "v", "tau"):
        raise ConfigError(f"signal must be q, v or tau, got {signal!r}", field="plots")
    if res.durations is None:
        raise ConfigError("the results carry no interval durations", field="plots")
    durations = res.durations
    period = float(np.sum(durations))
    tr = res.trajectory
    t0 = (cycle - 1) * period
    sel = (tr.t > t0 - 1e-12) & (tr.t <= t0 + period + 1e-12)
    if not np.any(sel):
        raise ConfigError(f"cycle {cycle} is not in the recorded trajectory", field="plots")
    data = getattr(tr, signal)[sel]
    label = {"q": "position [rad]", "v": "velocity [rad/s]", "tau": "torque [N m]"}[signal]
    fig = Figure(figsize=(6, 4))
    ax = fig.subplots()
    for j in range(data.shape[1]):
        ax.plot(tr.t[sel] - t0, data[:, j], label=f"joint {j + 1}")
    for t_end in np.cumsum(durations):
        ax.axvline(t_end, color="0.5", linestyle=":", linewidth=0.8)
    ax.axhline(0.0, color="0.3", linewidth=0.5)
    ax.set_xlabel(f"time in cycle {cycle} [s]")
    ax.grid(True, alpha=0.3)
    return _finish(fig, ax, path, label, title)


def plain_text(*items: Text | Legend | None) -> None:
    r"""Draw texts as the characters they hold: no mathtext, no LaTeX.

    Titles, labels and legend entries carry user strings (a robot's file name, a basis
    named in a sweep file); matplotlib would read ``$...$`` in them as mathtext (and a
    malformed one, ``x$\foo{$y``, raises while the figure is saved) or hand them to
    LaTeX when ``text.usetex`` is set. Tick labels are left alone: their formatters
    write mathtext on purpose (``10^{-3}`` on a log axis).

    Args:
        items: Text objects, and legends (whose entries are all made plain); None is skipped.
    """
    for item in items:
        for text in item.get_texts() if isinstance(item, Legend) else [] if item is None else [item]:
            text.set_parse_math(False)
            text.set_usetex(False)


def write_png(fig: Figure, path: str | Path, *, dpi: float = 110) -> Path:
    """Render ``fig`` as PNG into memory, then write it atomically to ``path``; returns the path.

    Rendered first and written whole through :func:`~cyclic_arm.io.atomic_write_bytes`:
    readers see the old figure or the new one, never half, and a symbolic link planted at
    ``path`` is replaced, never followed (``savefig(path)`` would write through it).

    Args:
        fig: the figure.
        path: the PNG file to write; its directory is created if missing.
        dpi: resolution [dots per inch].
    """
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return atomic_write_bytes(path, buf.getvalue())


def _finish(fig: Figure, ax: Axes, path: str | Path, ylabel: str, title: str) -> Path:
    """Label, legend, and write a figure as PNG [110 dpi]; returns the path."""
    plain_text(ax.set_ylabel(ylabel), ax.xaxis.label, ax.set_title(title) if title else None, ax.legend())
    fig.tight_layout()
    return write_png(fig, path)
