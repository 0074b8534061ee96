r"""How large ε may be before a law's cycle diverges on the first-order plant (no simulation).

The slow closed loop of :func:`cyclic_arm.laws.slow_radius` runs the law against the
exact recursion (4), z_k = L_k z_{k−1} + P_k w_k: it is the ε = 0 limit and says nothing
about the ε the robot runs at. This module keeps the law as it is (its plan is computed
with the nominal L_k, P_k, as in the simulator) and closes it on the plant to first order
in ε instead (:mod:`cyclic_arm.control.epsilon`):

* the *measured* end state of interval k is z_k = L̃_k x_{k−1} + P̃_k w_k, with
  L̃_k = L_k + εL_k⁽¹⁾ + τ_a L_k^{(a)} and P̃_k likewise, where x is the inner loop's
  slow state (q, η, η̇) the interval really starts from and τ_a = dt/2 the lag of the
  simulator's acceleration measurement (q̈ as the last step's Δq̇/dt);
* the *true* slow state advances as x_k = [q-rows of z_k; η, η̇-rows of L_k x_{k−1} + P_k w_k]:
  the encoder position is the arm's, while η and η̇ are the high-gain loop's own
  integrators of u = λ w, exact whatever ε is.

The distinction matters: law (5) plans from the measured q̇ = η − ε(B q̈ + c) and
q̈ = η̇ − ε ḣ, an O(ε) error that P_k⁻¹ amplifies (‖P_k⁻¹‖ ≈ 2e3 for poly3 at δ = 1 s).
That is what the spectral radius ρ(ε) of this cycle map shows and ρ(0) does not.

L̃ and P̃ are exactly affine in ε (the first-order end state is), so they are computed
once per controller and robot from two evaluations (:func:`first_order_plant` keeps them for
the next call). On a large arm (from :data:`SCAN_FROM` rows of the cycle matrix) the cycle
matrix is then a polynomial in ε taken once per law and plant
(:class:`~cyclic_arm.control.first_order_cycle.FirstOrderCycle`) and ρ comes from ARPACK
(:func:`~cyclic_arm.slow.spectral.spectral_radius`): each ρ(ε) of a scan costs O(d²), not the
d passes over the law and the O(d³) eigendecomposition it costs on the direct path, which
small cycles keep. :func:`epsilon_limit`
finds the largest ε with ρ(ε) < 1 by a scan on a log grid followed by bisection in
log ε. The search range is [``lo``, ``hi``] = [1e-6, 1e-1] by default: below 1e-6 the
first-order correction is far below the rounding of a 40-cycle run, above 1e-1 the
first-order expansion (ε ‖B⁻¹‖ small against the interval δ) has no meaning on the
bundled and example arms.

Limits of the prediction: it is linear (it says nothing about the region of attraction
of large initial errors) and first order (the O(ε²) terms, and the stiff fast transient
of the inner loop, are left out). It applies to the free arm with Section 2's high-gain
loop (triple integrator); the disturbance d only shifts the operating point.
"""

from __future__ import annotations

import functools
import weakref
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..checks import positive_number
from ..errors import ConfigError
from ..laws import UpdateLaw
from ..laws.base import affine_matrix
from ..robot import Robot
from ..slow.basis import LegendreBasis, MinEnergyBasis, Poly3Basis
from .cyclic import CyclicController
from .epsilon import corrected_maps_at
from .first_order_cycle import FirstOrderCycle

__all__ = [
    "SCAN_FROM",
    "SEARCH_RANGE",
    "EpsilonLimit",
    "FirstOrderPlant",
    "corrected_cycle_matrix",
    "corrected_radius",
    "epsilon_limit",
    "first_order_plant",
    "format_limit",
    "predicted_limit",
]

#: default search range of :func:`epsilon_limit` for ε [s/(kg m²)] (see the module text)
SEARCH_RANGE = (1e-6, 1e-1)
#: From this many rows of the cycle matrix on, ρ(ε) comes from :class:`FirstOrderCycle` (below: the
#: direct matrix and all its eigenvalues, cheaper there and the digits printed before the scan path).
SCAN_FROM = 200


@dataclass(frozen=True)
class FirstOrderPlant:
    """The cycle maps of the plant to first order in ε, as affine functions of ε.

    Attributes:
        L0, P0: the nominal maps L_k, P_k (ε = 0), as the law knows them.
        La, Pa: L_k + τ_a L_k^{(a)}, P_k + τ_a P_k^{(a)} (the measurement lag only).
        L1, P1: the first-order terms L_k⁽¹⁾, P_k⁽¹⁾ [per unit ε].
        n: joints (the position rows are the first n of each state).
        accel_lag: τ_a [s].
    """

    L0: tuple[np.ndarray, ...]
    P0: tuple[np.ndarray, ...]
    La: tuple[np.ndarray, ...]
    Pa: tuple[np.ndarray, ...]
    L1: tuple[np.ndarray, ...]
    P1: tuple[np.ndarray, ...]
    n: int
    accel_lag: float
    #: each law's :class:`FirstOrderCycle` on this plant, built at its first ρ(ε)
    _cycles: weakref.WeakKeyDictionary = field(
        default_factory=weakref.WeakKeyDictionary, init=False, repr=False, compare=False
    )

    def maps(self, eps: float) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """(L̃_k, P̃_k) at ``eps``: the measured end state's Jacobians."""
        return (
            [a + eps * b for a, b in zip(self.La, self.L1, strict=True)],
            [a + eps * b for a, b in zip(self.Pa, self.P1, strict=True)],
        )


#: the last plants computed, per live robot: id -> (weak reference, {key: plant}). ``check`` asks
#: for the same plant twice, from the controller that chooses ``eps = "auto"`` and from the one
#: built with its choice. (A Robot compares by value, so it cannot be a weak dictionary's key.)
_PLANTS: dict[int, tuple[weakref.ref, dict[tuple, FirstOrderPlant]]] = {}
#: plants kept per robot, the most recent (a sweep over many cycles on one robot keeps no more)
_KEEP = 4
#: the bases whose functions their name fixes (given the slow model, which the design's maps fix)
_NAMED_BASES = (Poly3Basis, MinEnergyBasis, LegendreBasis)


def first_order_plant(ctrl: CyclicController, robot: Robot, *, dt: float = 1e-3) -> FirstOrderPlant:
    """The first-order plant of ``ctrl``'s cycle on ``robot``, with the measurement lag of step ``dt`` [s].

    A second call for the same robot object, dt and an equal controller (the same cycle, slow
    maps L_k, P_k, targets and basis) returns the first call's plant without recomputing it.

    Raises:
        ConfigError: a slow model other than Section 2's triple integrator, or a mismatch
            between the robot and the cycle (from :func:`~cyclic_arm.control.epsilon.corrected_maps`).
    """
    lag = positive_number(dt, "simulation.dt", unit="s") / 2.0
    key = _plant_key(ctrl, float(dt))
    entry = _PLANTS.get(id(robot))
    if entry is None or entry[0]() is not robot:
        # the entry goes with the robot (its id is not reused before the callback has run)
        entry = _PLANTS[id(robot)] = (weakref.ref(robot, _forget(id(robot))), {})
    known = entry[1]
    plant = known.pop(key, None)
    if plant is None:
        plant = _first_order_plant(ctrl, robot, lag)
    known[key] = plant  # the most recent last
    while len(known) > _KEEP:
        del known[next(iter(known))]
    return plant


def _forget(key: int):
    """The callback that drops the plants of the robot with id ``key`` when it is collected."""
    return lambda _ref: _PLANTS.pop(key, None)


def _plant_key(ctrl: CyclicController, dt: float) -> tuple:
    """What the first-order plant depends on besides the robot: dt, the cycle, the design and the basis."""
    d, c, b = ctrl.design, ctrl.cycle, ctrl.basis
    # a named basis is its name; any other is the object itself (kept alive by the key, so its id stays its own)
    basis = (type(b).__name__, b.name) if type(b) in _NAMED_BASES else b
    arrays = (c.points, c.durations, d.targets, *d.L, *d.P)
    return (dt, basis, tuple((a.shape, np.ascontiguousarray(a, float).tobytes()) for a in arrays))


def _first_order_plant(ctrl: CyclicController, robot: Robot, lag: float) -> FirstOrderPlant:
    """:func:`first_order_plant` computed, with the measurement lag ``lag`` [s]."""
    # the end state is affine in ε: two evaluations give the lag-only part and the slope
    # analytic Jacobians: the plant's maps carry no difference step's rounding, and on a large arm
    # central differences were most of check's time (4N end states per interval)
    m1, m2 = corrected_maps_at(robot, ctrl.cycle, (1.0, 2.0), basis=ctrl.basis, accel_lag=lag, derivatives="analytic")
    l1 = [b - a for a, b in zip(m1["L"], m2["L"], strict=True)]
    p1 = [b - a for a, b in zip(m1["P"], m2["P"], strict=True)]
    la = [a - s for a, s in zip(m1["L"], l1, strict=True)]
    pa = [a - s for a, s in zip(m1["P"], p1, strict=True)]
    d = ctrl.design
    return FirstOrderPlant(tuple(d.L), tuple(d.P), tuple(la), tuple(pa), tuple(l1), tuple(p1), robot.nv, lag)


def corrected_cycle_matrix(law: UpdateLaw, plant: FirstOrderPlant, eps: float) -> np.ndarray:
    """Matrix of one cycle of ``law`` closed on ``plant`` at ``eps``, on (law state, x_r, z_r) deviations.

    The law is driven as the simulator drives it: ``plan(k, z)`` with the measured z at the
    interval start, ``observe(k, z)`` with the measured end state. A law whose
    :meth:`~cyclic_arm.laws.UpdateLaw.slow_start` replaces blocks by its own copy of the inner
    loop's integrators (``internal-state``, ``eps-corrected``) has that copy *as* those blocks
    of x: on the robot they are the same integrators of u = λ w (up to a constant offset the
    law's integrators absorb), so their difference is not a mode of the loop. Kept apart, it
    would show as a spurious Jordan block at eigenvalue 1. The map is affine, so
    its matrix comes from unit perturbations around an operating point (exact up to rounding).
    """
    d = law.design
    big_l, big_p = plant.maps(eps)
    n, N = plant.n, d.N
    saved = law.get_state()
    law.reset(d.targets[-1])
    x_law = law.get_state()
    m = x_law.size
    base = np.concatenate([x_law, d.targets[-1], d.targets[-1]])

    def cycle(s: np.ndarray) -> np.ndarray:
        law.set_state(s[:m])
        x, z = s[m : m + N].copy(), s[m + N :].copy()
        for k in range(d.r):
            # a law that keeps its own copy of the inner loop's integrators has them as x's blocks
            x = law.slow_start(x)
            w = law.plan(k, z)
            z = big_l[k] @ x + big_p[k] @ w
            x_slow = plant.L0[k] @ x + plant.P0[k] @ w
            x = np.concatenate([z[:n], x_slow[n:]])
            law.observe(k, z)
        return np.concatenate([law.get_state(), x, z])

    matrix = affine_matrix(cycle, base)
    law.set_state(saved)
    return matrix


def corrected_radius(law: UpdateLaw, plant: FirstOrderPlant, eps: float) -> float:
    """Spectral radius of :func:`corrected_cycle_matrix` (< 1: the cycle converges near the plan).

    From :data:`SCAN_FROM` rows on, the law's :class:`FirstOrderCycle` on ``plant`` (built at the
    first call, kept with the plant) gives the matrix, and ARPACK its largest eigenvalue; the two
    agree with the direct matrix's eigenvalues at rounding (``tests/control/test_epsilon_limit_scan.py``).
    """
    if law.get_state().size + 2 * law.design.N < SCAN_FROM:
        return float(np.max(np.abs(np.linalg.eigvals(corrected_cycle_matrix(law, plant, eps)))))
    cycle = plant._cycles.get(law)
    if cycle is None:
        cycle = plant._cycles[law] = FirstOrderCycle(law, plant)
    return cycle.radius(eps)


@dataclass(frozen=True)
class EpsilonLimit:
    """Outcome of :func:`epsilon_limit`.

    Attributes:
        law: law name.
        eps: the ε asked about [s/(kg m²)]; radius: ρ of the first-order cycle map there.
        limit: largest ε in ``search`` with ρ < 1 (``search[1]`` when ρ < 1 on the whole
            range, 0.0 when ρ ≥ 1 already at ``search[0]``).
        search: the search range (lo, hi).
        bounded: False when ρ < 1 up to ``search[1]`` (the limit lies beyond the range).
        slow_radius: ρ at ε = 0, or the function that computes it (the controller's
            ``slow_radius``), called at the first read of :attr:`radius0`: on a large arm it is an
            eigendecomposition that a caller after the limit alone does not need.
    """

    law: str
    eps: float
    radius: float
    limit: float
    search: tuple[float, float]
    bounded: bool
    slow_radius: float | Callable[[], float] = field(default=float("nan"), repr=False, compare=False)

    @functools.cached_property
    def radius0(self) -> float:
        """ρ at ε = 0 (the slow closed loop), computed at the first read."""
        s = self.slow_radius
        return float(s() if callable(s) else s)

    @property
    def within(self) -> bool:
        """``eps`` is predicted to converge (ρ(eps) < 1)."""
        return self.radius < 1.0


def epsilon_limit(
    ctrl: CyclicController,
    robot: Robot,
    eps: float,
    *,
    dt: float = 1e-3,
    search: tuple[float, float] = SEARCH_RANGE,
    grid: int = 25,
    rtol: float = 0.01,
    plant: FirstOrderPlant | None = None,
) -> EpsilonLimit:
    """ρ of ``ctrl``'s law on the first-order plant at ``eps``, and the largest ε with ρ < 1.

    Args:
        ctrl: the cycle controller (law, basis, cycle).
        robot: the arm it drives.
        eps: the ε to report ρ at [s/(kg m²)].
        dt: the simulation step [s] (sets the acceleration-measurement lag dt/2).
        search: (lo, hi) range of ε searched for the limit.
        grid: points of the log-spaced scan that brackets the first crossing of ρ = 1.
        rtol: relative width at which the bisection (in log ε) stops.
        plant: a precomputed :func:`first_order_plant` (to reuse across calls).

    Raises:
        ConfigError: a bad search range or ε, or a slow model without the first-order term.
    """
    lo, hi = (float(v) for v in search)
    if not (0 < lo < hi and np.isfinite(hi)):
        raise ConfigError(f"search range must satisfy 0 < lo < hi, got {search}", field="search")
    positive_number(eps, "controller.eps")
    plant = plant if plant is not None else first_order_plant(ctrl, robot, dt=dt)
    law = ctrl.law

    known: dict[float, float] = {}

    def rho(e: float) -> float:
        # kept: ρ at ``eps`` is often a point of the scan already (its lower end, for auto_eps)
        if e not in known:
            known[e] = corrected_radius(law, plant, e)
        return known[e]

    grid_eps = np.geomspace(lo, hi, max(int(grid), 2))
    prev, bounded, limit = None, False, hi
    for e in grid_eps:
        if rho(float(e)) >= 1.0:
            bounded = True
            if prev is None:
                limit = 0.0
            else:
                a, b = prev, float(e)  # ρ(a) < 1 ≤ ρ(b)
                while b / a > 1.0 + rtol:
                    mid = float(np.sqrt(a * b))
                    a, b = (mid, b) if rho(mid) < 1.0 else (a, mid)
                limit = a
            break
        prev = float(e)
    return EpsilonLimit(
        law=ctrl.law_name,
        eps=float(eps),
        radius=rho(float(eps)),
        limit=limit,
        search=(lo, hi),
        bounded=bounded,
        slow_radius=ctrl.slow_radius,
    )


def format_limit(rep: EpsilonLimit) -> str:
    """Two report lines: ρ at the scenario's ε and the predicted largest ε."""
    verdict = "stable" if rep.within else "NOT stable"
    lines = [
        f"spectral radius of the cycle on the first-order plant at eps = {rep.eps:.4g}: "
        f"{rep.radius:.6g} ({verdict}; law {rep.law!r}, its plan on the nominal L_k, P_k)"
    ]
    lo, hi = rep.search
    if not rep.bounded:
        lines.append(f"predicted largest eps: beyond {hi:.3g} (ρ < 1 on the whole search range [{lo:.3g}, {hi:.3g}])")
    elif rep.limit == 0.0:
        lines.append(f"predicted largest eps: below {lo:.3g} (ρ ≥ 1 on the whole search range [{lo:.3g}, {hi:.3g}])")
    else:
        lines.append(f"predicted largest eps: {rep.limit:.4g} (first order in ε; searched [{lo:.3g}, {hi:.3g}])")
    return "\n".join(lines)


def predicted_limit(ctrl: CyclicController, robot: Robot, dt: float) -> float:
    """The largest ε of :func:`epsilon_limit` alone (the search range's top when unbounded) [s/(kg m²)]."""
    plant = first_order_plant(ctrl, robot, dt=dt)
    return epsilon_limit(ctrl, robot, SEARCH_RANGE[0], dt=dt, plant=plant).limit


# the scenario room resolves ``eps = "auto"`` with this predictor; it may not import it itself
