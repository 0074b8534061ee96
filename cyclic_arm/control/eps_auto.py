r"""``eps = "auto"``: the largest ε predicted to converge nearly as fast as any ε can, never slower than the default.

The criterion, for a free arm and any update law:

1. ρ(ε), the spectral radius of one cycle of the law closed on the first-order plant
   (:func:`~cyclic_arm.control.epsilon_limit.corrected_radius`, which includes the lag dt/2
   of the acceleration measurement), is evaluated on a log grid of :data:`AUTO_GRID` values of
   ε over [``SEARCH_RANGE[0]``, :data:`AUTO_MARGIN` × the predicted largest ε with ρ < 1]. The
   margin keeps ε well inside the region where the first-order prediction is meant to hold.
2. A cycle cuts an error by ρ, so the cycles to cut it 10⁴-fold are N(ε) = ln 10⁻⁴ / ln ρ(ε).
   N* is the fewest on the grid (at ρ* = min ρ).
3. ε_auto is the largest ε of the grid with N(ε) ≤ (1 + :data:`AUTO_SLACK`) N*: at most 25 %
   more cycles than the fastest ε.
4. Never slower than the default: when the default ε₀ = :data:`DEFAULT_EPS` (that of
   ``[controller] eps`` and :class:`~cyclic_arm.sim.RunOptions`) is admissible (at or above the
   floor below, and ρ(ε₀) < 1), N(ε_auto) ≤ N(ε₀). Where step 3's ε needs more (it lies above
   ε₀ on an arm whose ρ grows slowly with ε, such as a light one), ε_auto is the largest of ε₀
   and the grid's ε at or above the floor with N ≤ N(ε₀). The slack of step 3 buys a larger ε
   where every ε converges about as fast; it never costs cycles against the default.

Why the largest: the velocity loop f = −(1/ε)(q̇ − η) has the gain 1/ε. A velocity error
of e [rad/s] costs e/ε [N m] of effort, and sensor noise on q̇ passes into the torque
at the same gain. So, among ε that converge about as fast, the largest uses the least
effort for a given error and amplifies noise the least. The torques of the plan itself do
not bound ε: at the slow level f = B q̈ + c + O(ε) (Section 2). ``cyclic-arm check`` compares
them with the effort limits for any ε.

On a plant advanced tick by tick (an engine, or hardware) the velocity loop is applied once
per tick: its gain per tick, dt/ε, is kept ≤ 1 by raising ε_auto to dt (``floor``). Below it
the motor torque a tick commands, (1/ε)(η − q̇) with q̇ read at the tick's start, grows as
dt·q̈/ε and trips the effort limits (measured on MuJoCo at ε ≈ 1.5e-4 on the panda, UR5e and
xArm6: "commanded torque beyond 2 × its effort limit"). The floor guards those limits, so it
applies only to an arm with an effort limit on some joint (finite and > 0, as the servo's
watchdog reads them); an arm with none has nothing it guards (a 5-link pendulum without
limits converges on MuJoCo in 2 cycles at ε = 1.6e-5). Where the floor applies and no ε at
or above it is predicted to converge, "auto" is refused: below it the effort limits trip,
above it the cycle is predicted to diverge. Our own plant integrates the loop within the
step and takes no floor.

The ``eps-corrected`` law's maps depend on ε. Its ρ(ε) is that of the law built with the
maps at that ε (:func:`~cyclic_arm.control.epsilon.corrected_maps_at`: one pass of RNEA
for the whole grid).

Limit of the prediction: it is first order in ε, and the fast time constant of the loop is
about ε·λ_max(B). On a heavy arm (λ_max(B) ≈ 50 kg m² on the 5-link pendulum, so 0.05 s
at ε = 1e-3) it overestimates ρ near its predicted limit (1.15 predicted against 0.76
measured per cycle at 1e-3). That makes the choice conservative: a smaller ε than needed,
or, where the tick floor applies, a refusal of a dt that would converge.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..robot import Robot
from .cyclic import CyclicController
from .epsilon import corrected_maps_at
from .epsilon_limit import SEARCH_RANGE, corrected_radius, epsilon_limit, first_order_plant

__all__ = ["AUTO_GRID", "AUTO_MARGIN", "AUTO_SLACK", "DEFAULT_EPS", "AutoEps", "auto_eps", "guards_effort"]

#: ε values of the log grid the rate is predicted on.
AUTO_GRID = 25
#: The grid ends at this fraction of the predicted largest ε with ρ < 1.
AUTO_MARGIN = 0.5
#: ε_auto may need at most this fraction more cycles than the fastest ε of the grid.
AUTO_SLACK = 0.25
#: The default ε [s/(kg m²)] (``[controller] eps``, ``RunOptions.eps``): "auto" is never predicted slower.
DEFAULT_EPS = 1e-3
#: ρ below this counts as this (a deadbeat law at ε → 0 has ρ = 0, and ln 0 = −∞).
_RHO_FLOOR = 1e-12
#: The error reduction the cycles are counted for.
_REDUCTION = 1e-4


@dataclass(frozen=True)
class AutoEps:
    """The ε that ``eps = "auto"`` chose, and why.

    Attributes:
        eps: the chosen ε [s/(kg m²)]. radius: its predicted ρ. cycles: its predicted N.
        best_eps, best_radius, best_cycles: the fastest ε of the grid, its ρ* and N*.
        limit: the predicted largest ε with ρ < 1 (the search range's top when unbounded).
        law: the law's name. floor: the smallest ε allowed (dt on a tick plant, else 0).
        default_cycles: N at :data:`DEFAULT_EPS` (inf where it is not admissible).
        capped: step 4 lowered the ε of step 3 to need no more cycles than the default.
        floor_waived: a floor was asked for, but no joint has an effort limit for it to guard.
    """

    eps: float
    radius: float
    cycles: float
    best_eps: float
    best_radius: float
    best_cycles: float
    limit: float
    law: str
    floor: float = 0.0
    default_cycles: float = float("inf")
    capped: bool = False
    floor_waived: bool = False

    def why(self) -> str:
        """Why this ε: the criterion and the predicted rates it compared."""
        cap, default = "", ""
        if self.capped:
            cap = f", and no more than at the default ε = {DEFAULT_EPS:g}"
            default = f" and {self.default_cycles:.1f} at the default"
        return (
            f"the largest ε predicted to need at most {100 * AUTO_SLACK:.0f} % more cycles than the fastest{cap} "
            f"(ρ = {self.radius:.3g}, {self.cycles:.1f} cycles per 10⁴-fold cut, against ρ* = "
            f"{self.best_radius:.3g}, {self.best_cycles:.1f} at ε = {self.best_eps:.3g}{default}; "
            f"law {self.law!r}, ρ < 1 up to {self.limit:.3g})"
            + (
                f"; raised to dt = {self.floor:.3g}, as a tick plant applies the loop once per tick"
                if self.floor and self.eps == self.floor and not self.capped
                else ""
            )
            + (
                "; not raised to dt on this tick plant: no joint has an effort limit for the floor to guard"
                if self.floor_waived
                else ""
            )
        )

    def reason(self) -> str:
        """One line: the chosen ε and why."""
        return f'eps = "auto": {self.eps:.4g}, {self.why()}'

    def record(self) -> dict[str, Any]:
        """JSON-able facts for ``Results.meta["eps_auto"]`` and the studies' records."""
        return {
            "criterion": f"largest eps with at most {AUTO_SLACK:g} more predicted cycles than the fastest, and "
            f"no more than at the default eps = {DEFAULT_EPS:g} where that converges; at least dt "
            "on a tick plant with effort limits",
            "eps": self.eps,
            "radius": self.radius,
            "cycles": self.cycles,
            "best_eps": self.best_eps,
            "best_radius": self.best_radius,
            "best_cycles": self.best_cycles,
            "predicted_limit": self.limit,
            "fraction": self.eps / self.limit,
            "law": self.law,
            "floor": self.floor,
            "default_cycles": self.default_cycles,
            "capped": self.capped,
            "floor_waived": self.floor_waived,
            "why": self.why(),
            "reason": self.reason(),
        }


def guards_effort(robot: Robot) -> bool:
    """Whether ``robot`` has an effort limit (finite and > 0, as the servo's watchdog reads it) on some joint."""
    effort = np.asarray(robot.effort_limit, float)
    return bool(np.any(np.isfinite(effort) & (effort > 0)))


def _cycles(rho: float) -> float:
    """N = ln 10⁻⁴ / ln ρ: cycles to cut an error 10⁴-fold (inf when ρ ≥ 1)."""
    if not rho < 1.0:
        return float("inf")
    return float(np.log(_REDUCTION) / np.log(max(rho, _RHO_FLOOR)))


def auto_eps(
    ctrl: CyclicController,
    robot: Robot,
    dt: float,
    *,
    corrected_options: dict[str, Any] | None = None,
    floor: float = 0.0,
) -> AutoEps:
    """The ε of ``eps = "auto"`` for ``ctrl`` on ``robot`` at the step ``dt`` [s] (the module's criterion).

    Args:
        ctrl: the controller (its law, basis and cycle); for ``eps-corrected`` its maps are
            rebuilt at each ε of the grid.
        robot: the arm.
        dt: the simulation step [s].
        corrected_options: for ``eps-corrected``, the options of its maps besides ε
            (``scale``, ``form``, ``accel_lag``).
        floor: the smallest ε to choose [s/(kg m²)]: dt on a plant advanced tick by tick. It
            guards the effort limits (module text), so it is waived for an arm with none
            (:func:`guards_effort`).

    Raises:
        ConfigError: no ε of the search range is predicted to converge, or none at or above ``floor``
            (where it applies).
    """
    plant = first_order_plant(ctrl, robot, dt=dt)
    corrected = ctrl.law_name == "eps-corrected"
    options = corrected_options if corrected else None
    if corrected:
        limit = _corrected_limit(ctrl, robot, plant, corrected_options or {})
    else:
        limit = epsilon_limit(ctrl, robot, SEARCH_RANGE[0], dt=dt, plant=plant).limit
    if not limit > SEARCH_RANGE[0]:
        raise ConfigError(
            "no ε is predicted to converge for this cycle and law; give eps as a number", field="controller.eps"
        )
    waived = floor > 0 and not guards_effort(robot)
    floor = 0.0 if waived else float(floor)  # the floor guards effort limits; with none it guards nothing
    grid = np.geomspace(SEARCH_RANGE[0], AUTO_MARGIN * limit, AUTO_GRID)
    radii = np.array(_radii(ctrl, robot, plant, grid, options))
    cycles = np.array([_cycles(r) for r in radii])
    best = int(np.argmin(cycles))
    ok = np.flatnonzero(cycles <= (1.0 + AUTO_SLACK) * cycles[best])
    pick = int(ok.max())
    eps, radius = float(grid[pick]), float(radii[pick])
    if eps < floor:
        if not floor < limit:  # below the margin, still predicted to converge: the tick's own bound wins
            raise ConfigError(
                f"no ε at or above dt = {floor:g} s is predicted to converge (ρ < 1 up to {limit:.3g}), "
                "and a tick plant applies the loop once per tick (below dt the motor torque trips the "
                "effort limits): lower dt, or give eps as a number",
                field="controller.eps",
            )
        eps = floor
        radius = _radii(ctrl, robot, plant, np.array([eps]), options)[0]
    # step 4: never predicted slower than the default ε where the default is admissible
    default_cycles, capped = float("inf"), False
    if DEFAULT_EPS >= floor:
        default_radius = float(_radii(ctrl, robot, plant, np.array([DEFAULT_EPS]), options)[0])
        default_cycles = _cycles(default_radius)  # inf where ρ(ε₀) ≥ 1: then nothing to keep up with
        if _cycles(radius) > default_cycles:
            keep = [
                (float(e), float(r))
                for e, r, n in zip(grid, radii, cycles, strict=True)
                if e >= floor and n <= default_cycles
            ]
            eps, radius = max([*keep, (DEFAULT_EPS, default_radius)])
            capped = True
    return AutoEps(
        eps=eps,
        radius=float(radius),
        cycles=_cycles(radius),
        best_eps=float(grid[best]),
        best_radius=float(radii[best]),
        best_cycles=float(cycles[best]),
        limit=float(limit),
        law=ctrl.law_name,
        floor=float(floor),
        default_cycles=default_cycles,
        capped=capped,
        floor_waived=waived,
    )


def _radii(
    ctrl: CyclicController, robot: Robot, plant, grid: np.ndarray, corrected_options: dict[str, Any] | None
) -> list[float]:
    """ρ(ε) on ``grid``; for ``eps-corrected`` each with the law built on the maps at that ε."""
    if corrected_options is None:
        return [corrected_radius(ctrl.law, plant, float(e)) for e in grid]
    maps = corrected_maps_at(robot, ctrl.cycle, tuple(float(e) for e in grid), basis=ctrl.basis, **corrected_options)
    return [corrected_radius(_with_maps(ctrl, m).law, plant, float(e)) for e, m in zip(grid, maps, strict=True)]


def _with_maps(ctrl: CyclicController, maps: dict[str, Any]) -> CyclicController:
    """``ctrl``'s cycle, gain and basis with the ``eps-corrected`` law on ``maps``."""
    return CyclicController(ctrl.cycle, gain=ctrl.gain, basis=ctrl.basis, law="eps-corrected", law_options=maps)


def _corrected_limit(ctrl: CyclicController, robot: Robot, plant, options: dict[str, Any]) -> float:
    """The largest ε of a log scan with ρ < 1 for ``eps-corrected`` (the top of the range when none fails)."""
    scan = np.geomspace(*SEARCH_RANGE, AUTO_GRID)
    radii = _radii(ctrl, robot, plant, scan, options)
    limit = 0.0
    for e, r in zip(scan, radii, strict=True):
        if not r < 1.0:
            break
        limit = float(e)
    return limit
