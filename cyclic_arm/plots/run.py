"""The figures of one run, written by ``cyclic-arm run --plots DIR``.

Composes the figure functions of :mod:`cyclic_arm.plots` (the same code that draws the
paper's figures): one semilog convergence plot per slow-state block (errors per point
per cycle), and the joint positions, velocities and torques of the last cycle with the
interval ends marked. Reads Results only. Each PNG is rendered in memory and written
atomically (:func:`~cyclic_arm.plots.figures.write_png`): what was planted at its path
(a symbolic link, a hard link, a FIFO) is replaced, never written through.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError
from ..results import Results
from .figures import plot_convergence, plot_cycle_signal

__all__ = ["write_run_plots"]

def write_run_plots(res: Results, out_dir: str | Path) -> list[Path]:
    """Write the run's PNGs into ``out_dir`` and return their paths.

    Files: ``convergence_<block>.png`` for each block of ``res.blocks``, and
    ``last_cycle_q.png``, ``last_cycle_v.png``, ``last_cycle_tau.png`` when the run has a
    recorded trajectory.

    Args:
        res: the run.
        out_dir: directory to write into (created if missing).

    Raises:
        ConfigError: the run completed no cycle.
    """
    if res.cycles == 0:
        raise ConfigError("the run completed no cycle: nothing to plot", field="--plots")
    out = Path(out_dir)
    paths = []
    for block in res.blocks:
        unit = res.unit(block)
        paths.append(plot_convergence(
            res.errors[block], out / f"convergence_{block}.png",
            ylabel=f"max |{block} error| [{unit}]", title=f"{res.robot}: {block} error per point",
        ))
    if res.trajectory is not None:
        h = res.cycles
        for sig in ("q", "v", "tau"):
            paths.append(plot_cycle_signal(
                res, h, sig, out / f"last_cycle_{sig}.png",
                title=f"{res.robot}: cycle {h}",
            ))
    return paths
