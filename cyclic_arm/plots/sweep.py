"""The figure of a sweep: the measured rate per cycle and the final error against ε."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure

from .figures import plain_text, write_png

__all__ = ["RATE_CLIP", "amplitude_label", "plot_sweep"]

#: Rates above this are drawn at it (as triangles) so the stable range stays readable.
RATE_CLIP = 1.5


def amplitude_label(a: Any) -> str:
    """The disturbance amplitude of a sweep row as a label ("file" when the file's is used)."""
    if a is None:
        return "file"
    if isinstance(a, tuple):
        return "[" + ", ".join(f"{x:g}" for x in a) + "]"
    return f"{a:g}"


def plot_sweep(rows: list[dict[str, Any]], path: str | Path, *, title: str = "") -> Path:
    """Two panels against ε: the measured rate per cycle and the final position error.

    One line per (basis, gain, amplitude): colour by gain and amplitude, line style by
    basis; diverged runs are marked ×, rates above :data:`RATE_CLIP` are drawn at it as ▲.
    """
    groups: dict[tuple[str, float, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["basis"], r["gain"], amplitude_label(r["amplitude"])), []).append(r)
    bases = sorted({k[0] for k in groups})
    styles = dict(zip(bases, ("-", "--", ":", "-."), strict=False))
    colours = {k: f"C{i}" for i, k in enumerate(sorted({(k[1], k[2]) for k in groups}))}
    fig = Figure(figsize=(11, 4.5))
    ax, ax2 = fig.subplots(1, 2)
    for (basis, gain, amp), rs in sorted(groups.items()):
        rs = sorted(rs, key=lambda r: r["eps"])
        eps = np.array([r["eps"] for r in rs])
        rate = np.nan_to_num(np.array([r["rate"] for r in rs], float), nan=np.inf)
        shown = np.minimum(rate, RATE_CLIP)
        fin = np.array([r["final_position"] for r in rs], float)
        div = np.array([r["diverged"] for r in rs])
        col, ls = colours[(gain, amp)], styles.get(basis, "-")
        label = f"{basis}, gain {gain:g}" + (f", d {amp}" if amp != "file" else "")
        ax.semilogx(eps, shown, ls, color=col, marker="o", label=label)
        ax.semilogx(eps[rate > RATE_CLIP], shown[rate > RATE_CLIP], "^", color=col, markersize=9)
        ax2.loglog(eps, fin, ls, color=col, marker="o", label=label)
        for a, y in ((ax, shown), (ax2, fin)):
            if div.any():
                a.plot(eps[div], y[div], "x", color="k", markersize=10, mew=2)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_ylim(0.0, RATE_CLIP + 0.05)
    plain_text(ax.set_xlabel("ε"), ax.set_ylabel(f"measured rate per cycle (▲: > {RATE_CLIP:g})"),
               ax2.set_xlabel("ε"), ax2.set_ylabel("final max position error [rad]"), ax.legend(fontsize=8),
               fig.suptitle(title or "convergence rate per cycle (× = diverged)"))
    for a in (ax, ax2):
        a.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return write_png(fig, path)
