"""Reports of a sweep's rows: a Markdown table (the plot of the rate against ε is :mod:`cyclic_arm.plots.sweep`)."""

from __future__ import annotations

from typing import Any

from ..plots.sweep import RATE_CLIP, amplitude_label, plot_sweep

__all__ = ["RATE_CLIP", "REPORT_FILES", "format_markdown", "plot_sweep"]

#: The report files a sweep writes beside ``sweep.csv``; a new sweep removes them when it starts.
REPORT_FILES = ("sweep.md", "sweep.png")


def format_markdown(rows: list[dict[str, Any]], *, note: str | None = None) -> str:
    """Markdown table: ε, gain, basis, [amplitude,] rate, cycles to 1e-6 rad, final errors, diverged.

    The amplitude column is left out when the sweep does not vary it. An ε resolved from
    ``"auto"`` (a row with ``eps_auto_limit``) is marked "(auto)". ``note`` (e.g. that the
    sweep was interrupted and the table has only its completed runs) heads the table.
    """
    amp = any(r["amplitude"] is not None for r in rows)
    head = (
        "| ε | gain | basis |"
        + (" amplitude [N m] |" if amp else "")
        + " rate / cycle | cycles to 1e-6 rad | final position [rad] | final velocity [rad/s] | diverged |"
    )
    lines = ([f"**{note}**", ""] if note else []) + [head, "|" + "---|" * (9 if amp else 8)]
    for r in sorted(rows, key=lambda r: r["index"]):
        c = r["cycles_to_1e-6"]
        lines.append(
            f"| {r['eps']:g}{' (auto)' if r.get('eps_auto_limit') is not None else ''} | {r['gain']:g} | {r['basis']} |"
            + (f" {amplitude_label(r['amplitude'])} |" if amp else "")
            + f" {r['rate']:.3f} | {'—' if c is None else c} | {r['final_position']:.2e} | "
            f"{r['final_velocity']:.2e} | {'yes' if r['diverged'] else 'no'} |"
        )
    return "\n".join(lines) + "\n"
