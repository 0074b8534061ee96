"""Reports of a sweep's rows: a Markdown table and a plot of the rate against ε."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np

__all__ = ["format_markdown", "plot_sweep"]


def _amp(a: Any) -> str:
    if a is None:
        return "file"
    if isinstance(a, tuple):
        return "[" + ", ".join(f"{x:g}" for x in a) + "]"
    return f"{a:g}"


def format_markdown(rows: list[dict[str, Any]]) -> str:
    """Markdown table: ε, gain, basis, amplitude, rate, cycles to 1e-6 rad, final errors, diverged."""
    head = ("| ε | gain | basis | amplitude [N m] | rate / cycle | cycles to 1e-6 rad | final position [rad] "
            "| final velocity [rad/s] | diverged |")
    lines = [head, "|" + "---|" * 9]
    for r in sorted(rows, key=lambda r: r["index"]):
        c = r["cycles_to_1e-6"]
        lines.append(
            f"| {r['eps']:g} | {r['gain']:g} | {r['basis']} | {_amp(r['amplitude'])} | {r['rate']:.3f} | "
            f"{'—' if c is None else c} | {r['final_position']:.2e} | {r['final_velocity']:.2e} | "
            f"{'yes' if r['diverged'] else 'no'} |"
        )
    return "\n".join(lines) + "\n"


def plot_sweep(rows: list[dict[str, Any]], path: str | Path, *, title: str = "") -> Path:
    """Measured rate per cycle against ε, one line per (basis, gain, amplitude); diverged runs as ×.

    Rates ≥ 1 (and diverged runs) are drawn at their value, clipped to 2 for visibility.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    groups: dict[tuple[str, float, str], list[dict[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["basis"], r["gain"], _amp(r["amplitude"])), []).append(r)
    fig, ax = plt.subplots(figsize=(7.5, 4.5))
    styles = {b: s for b, s in zip(sorted({k[0] for k in groups}), ("-", "--", ":", "-."), strict=False)}
    for (basis, gain, amp), rs in sorted(groups.items()):
        rs = sorted(rs, key=lambda r: r["eps"])
        eps = np.array([r["eps"] for r in rs])
        rate = np.clip(np.nan_to_num(np.array([r["rate"] for r in rs], float), nan=2.0, posinf=2.0), 0, 2)
        label = f"{basis}, gain {gain:g}" + (f", d {amp}" if amp != "file" else "")
        line, = ax.semilogx(eps, rate, styles.get(basis, "-"), marker="o", label=label)
        div = np.array([r["diverged"] for r in rs])
        if div.any():
            ax.semilogx(eps[div], rate[div], "x", color=line.get_color(), markersize=10, mew=2)
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_xlabel("ε")
    ax.set_ylabel("measured rate per cycle")
    ax.set_title(title or "convergence rate per cycle (× = diverged)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    tmp.replace(path)
    return path
