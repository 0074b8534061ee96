r"""The region of convergence sampled on the simulated cycle map (ε ≠ 0), end of Section 2.

The initial errors considered are those the simulator starts from: the robot at rest, in
equilibrium, at q_r^d + e. The estimate draws initial errors on the boundaries of growing
level sets {V(e) = c} of the slow loop's Lyapunov function (:mod:`cyclic_arm.analysis.lyapunov`),
simulates each on the robot, and reports the largest level whose sampled errors (and those
of every smaller level) all converged, with the sample counts.

With ``eps = "auto"`` the ε is resolved once for the study, as a run resolves it
(:func:`~cyclic_arm.scenario.build.resolve_eps`), and every sample runs at that number.
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Executor
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from ..analysis.lyapunov import lyapunov
from ..budgets import check_simulations
from ..checks import count, positive_number
from ..control.cyclic import CyclicController
from ..control.eps_auto import AUTO_SLACK
from ..errors import ConfigError
from ..scenario import run_scenario
from ..scenario.build import load_scenario_robot, resolve_eps

__all__ = ["MAX_RADIUS", "LevelSample", "RegionEstimate", "check_region", "estimate_region", "run_offset"]

#: Largest extent of the sampled level sets [rad, or m on a prismatic joint]: an initial error of
#: 100 rad is 16 turns of a joint, beyond any basin worth estimating, and V(e) ∝ |e|² overflows
#: long before 1e300.
MAX_RADIUS = 100.0


@dataclass(frozen=True)
class LevelSample:
    """Outcome of the samples on one level set {V(e) = level}.

    Attributes:
        level: the value c of V; radius_min/radius_max: its Euclidean extent [rad].
        samples: number of sampled initial errors; converged: how many converged.
        worst: largest ratio of final to peak position error among the samples.
    """

    level: float
    radius_min: float
    radius_max: float
    samples: int
    converged: int
    worst: float


@dataclass(frozen=True)
class RegionEstimate:
    """Sampling estimate of the region of convergence.

    Attributes:
        levels: per level set, what the samples did (increasing levels).
        level: largest level c whose sampled errors, and those of all smaller levels,
            all converged (0 when the first level already fails).
        eps: ε of the simulations [s/(kg m²)]; cycles: cycles simulated per sample.
        shrink: a sample converged when it did not diverge and its last cycle's position
            error is ≤ shrink × its peak error over the run.
        eps_auto: when the scenario said ``eps = "auto"``, how ε was chosen: the record of
            :func:`~cyclic_arm.scenario.build.resolve_eps`; None when ε was given.
    """

    levels: tuple[LevelSample, ...]
    level: float
    eps: float
    cycles: int
    shrink: float
    eps_auto: dict[str, Any] | None = None

    def eps_text(self) -> str:
        """ε of the simulations, and for "auto" the criterion and the predicted largest ε."""
        a = self.eps_auto
        if a is None:
            return f"ε = {self.eps:g}"
        return (f'ε = {self.eps:.4g} ("auto": within {100 * AUTO_SLACK:.0f} % of the fastest predicted rate; '
                f'ρ < 1 up to {a["predicted_limit"]:.4g})')

    def format(self) -> str:
        """Table of the levels and the estimate."""
        head = f"{'level V':>11} {'|e| min':>9} {'|e| max':>9} {'samples':>8} {'converged':>10} {'worst ratio':>12}"
        rows = [head, "-" * len(head)]
        for s in self.levels:
            rows.append(f"{s.level:>11.4g} {s.radius_min:>9.4f} {s.radius_max:>9.4f} {s.samples:>8d} "
                        f"{s.converged:>10d} {s.worst:>12.3g}")
        total = sum(s.samples for s in self.levels)
        rows.append(f"estimate: V(e) ≤ {self.level:.4g} ({total} simulated initial errors, {self.eps_text()}, "
                    f"{self.cycles} cycles, converged = final ≤ {self.shrink:g} × peak error)")
        return "\n".join(rows)


def run_offset(scenario, offset: tuple[float, ...], cycles: int) -> tuple[bool, float, float]:
    """Simulate ``scenario`` from the initial offset ``offset`` [rad].

    Returns:
        (diverged, final position error, peak position error over the cycles) [rad].

    A top-level function so that process pools and Dask workers can run it.
    """
    sim = replace(scenario.simulation, initial_offset=tuple(float(x) for x in offset), record=False)
    res = run_scenario(replace(scenario, simulation=sim), cycles=cycles)
    e = res.max_errors()[:, 0] if res.cycles else np.array([np.inf])
    return bool(res.diverged), float(e[-1]), float(np.max(e))


def check_region(scenario, *, levels: int, samples: int, max_radius: float, cycles: int,
                 max_steps: float | None = None) -> None:
    """Refuse a region study over its budget, before any work.

    Its levels × samples simulations of ``cycles`` cycles take the step budget of one run
    (:func:`~cyclic_arm.budgets.check_simulations`).

    Raises:
        ConfigError: a bad count, ``max_radius`` beyond :data:`MAX_RADIUS`, or too many steps in all
            (naming ``samples`` or ``levels``, whichever is larger).
    """
    for name, val in (("levels", levels), ("samples", samples), ("cycles", cycles)):
        count(val, name)
    positive_number(max_radius, "max_radius", unit="rad")
    if max_radius > MAX_RADIUS:
        raise ConfigError(f"must be at most {MAX_RADIUS:g} rad (an initial error of {MAX_RADIUS:g} rad is 16 turns of "
                          f"a joint), got {max_radius:g}", field="max_radius")
    dt = float(scenario.simulation.dt)
    per_cycle = sum(max(1, round(float(d) / dt)) for d in scenario.cycle.durations)
    check_simulations(float(levels) * float(samples), float(cycles) * per_cycle,
                      field="samples" if samples >= levels else "levels", max_steps=max_steps)


def estimate_region(
    scenario,
    controller: CyclicController,
    *,
    levels: int = 6,
    samples: int = 8,
    max_radius: float = 2.0,
    cycles: int = 25,
    shrink: float = 0.1,
    seed: int = 0,
    executor: Executor | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> RegionEstimate:
    """Sample initial errors on growing level sets of V and simulate each.

    Args:
        scenario: the scenario (robot, cycle, ε, disturbance) to simulate; ``eps = "auto"``
            is resolved here, once (:func:`~cyclic_arm.scenario.build.resolve_eps`), and
            recorded in the estimate's ``eps_auto``.
        controller: its controller (for the Lyapunov function).
        levels: number of level sets, geometrically spaced so the largest reaches
            ``max_radius`` [rad] along its longest axis and the smallest is 1/16 of it.
        samples: initial errors per level (uniform directions, seeded).
        max_radius: Euclidean extent of the largest level set [rad].
        cycles: cycles per simulation.
        shrink: a sample converged when it did not diverge and its last cycle's
            position error is ≤ ``shrink`` × its peak position error over the run (the
            ε-induced error of the nominal cycle does not scale with e, so the peak,
            not |e|, is the reference).
        seed: seed of the directions.
        executor: runs the simulations (None: serially here).
        progress: called with (done, total) simulations, first (0, total), as they complete.

    Raises:
        ConfigError: a bad argument, a study over the budget (:func:`check_region`), or an
            ``eps = "auto"`` that cannot be resolved.
    """
    check_region(scenario, levels=levels, samples=samples, max_radius=max_radius, cycles=cycles)
    if not (0 < shrink < 1):
        raise ConfigError(f"must be in (0, 1), got {shrink!r}", field="shrink")
    auto = None
    if scenario.controller.eps == "auto":
        # once here: left to each sample's run, "auto" would be predicted again per simulation
        # (about 0.5 s each on the two-link arm), all to the same number
        scenario, auto = resolve_eps(scenario, load_scenario_robot(scenario.robot))
    lyap = lyapunov(controller)
    lam_min = float(np.linalg.eigvalsh(lyap.Xe)[0])
    top = max_radius**2 * lam_min
    cs = top * np.geomspace(1.0 / 256.0, 1.0, int(levels)) if levels > 1 else np.array([top])
    rng = np.random.default_rng(seed)
    n = controller.cycle.n
    offsets = []
    for c in cs:
        d = rng.standard_normal((int(samples), n))
        scale = np.sqrt(c / np.einsum("si,ij,sj->s", d, lyap.Xe, d))
        offsets.append(d * scale[:, None])
    flat = [tuple(e) for block in offsets for e in block]
    args = ([scenario] * len(flat), flat, [int(cycles)] * len(flat))
    runs = executor.map(run_offset, *args) if executor is not None else map(run_offset, *args)
    outcomes = []
    if progress is not None:
        progress(0, len(flat))
    for res in runs:
        outcomes.append(res)
        if progress is not None:
            progress(len(outcomes), len(flat))
    out, best, ok_so_far, i = [], 0.0, True, 0
    for c, block in zip(cs, offsets, strict=True):
        conv, worst = 0, 0.0
        for _ in block:
            div, fin, peak = outcomes[i]
            i += 1
            ratio = fin / peak if np.isfinite(fin) and peak > 0 else (0.0 if fin == 0 else np.inf)
            worst = max(worst, ratio if not div else np.inf)
            conv += int(not div and ratio <= shrink)
        lo, hi = lyap.radii(float(c))
        out.append(LevelSample(float(c), lo, hi, len(block), conv, worst))
        ok_so_far = ok_so_far and conv == len(block)
        if ok_so_far:
            best = float(c)
    return RegionEstimate(tuple(out), best, float(scenario.controller.eps), int(cycles), float(shrink), auto)
