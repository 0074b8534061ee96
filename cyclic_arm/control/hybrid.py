r"""The hybrid force/position cycle controller of Section 3.

A cycle is given as joint configurations q_k^d, projected here onto the controller's
surface model ṽ(q) = 0, and normal forces χ_k^d [N]. A coordinate-partitioning chart
(:class:`~cyclic_arm.constraint.Chart`) chosen well-conditioned at every point gives
ζ_k^d = (q_k^d)_I. The controller then runs the *unchanged*
:class:`~cyclic_arm.controller.CyclicController` (law (5), the lifted-form laws) on the
stacked slow model (ρ, χ) of :mod:`cyclic_arm.slow.hybrid`, whose points are the
stacked vectors [ζ_k^d; χ_k^d].

The controller sees the surface only through the :class:`~cyclic_arm.constraint.Constraint`
interface (no Pinocchio here); the model may differ from the true surface (the last
paragraph of Section 3), as long as G̃ = [∂s̃/∂ζ'; ∂ṽ/∂q] has full rank at the points.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from ..constraint.base import Constraint, project
from ..constraint.chart import PARTITION_COND_LIMIT, Chart, choose_partition
from ..constraint.decomposition import check_G
from ..cycle import Cycle
from ..errors import ConfigError, ConstraintError
from ..inner.tangential import check_feedforward_gain
from ..slow import Basis, hybrid_basis, hybrid_model
from .cyclic import CyclicController
from .layout import ErrorLayout

__all__ = ["HybridCycleController"]


class HybridCycleController:
    r"""Cycle controller for (ζ, χ) on a constrained arm (Section 3).

    Args:
        constraint: the controller's surface model ṽ (possibly approximate).
        points: r×n joint configurations [rad]; each is projected onto ṽ = 0.
        forces: r×m normal forces χ_k^d [N] (a length-r list when m = 1).
        durations: r interval durations δ_k [s].
        gain: E_k = gain·I (or matrices) on the stacked state, for law (5).
        basis: ``"poly3"`` (λ = poly3 on ζ, μ = bump on χ) or a Basis with n channels
            and 3(n−m)+m parameters.
        law: update law name (``"paper"``, ``"lifted-lqr"``).
        law_options: extra law keyword arguments.
        independent: joints used as ζ; default: the partition best conditioned at
            every projected point.
        tangential_feedforward: k ∈ [0, 1], the share of the tangential reaction measured by a
            force/torque sensor (one tick late) that law (10) feeds forward,
            f = law (10) − k r̂^t (:mod:`cyclic_arm.inner.tangential`); 0 (the default) is law (10)
            as written. On a surface with Coulomb friction the update law converges with
            k = 0.5 where it does not with k = 0 (docs/servo.md, "Coulomb friction on a
            surface"). Our plant honours it. The ticked plants read no tangential force: a
            scenario is refused there, but ``simulate`` on them runs law (10) without it.

    Attributes:
        joint_points: the projected q_k^d (r×n) [rad].
        tangential_feedforward: the feed-forward gain k of the measured tangential reaction [1].
        forces: χ_k^d (r×m) [N].
        chart: the chart s̃ (its ``independent`` joints are ζ).
        cyclic: the composed :class:`CyclicController` on the stacked model.
    """

    def __init__(
        self,
        constraint: Constraint,
        points: np.ndarray | Sequence[Sequence[float]],
        forces: np.ndarray | Sequence[float] | Sequence[Sequence[float]],
        durations: np.ndarray | Sequence[float],
        *,
        gain: float | np.ndarray = 0.5,
        basis: str | Basis = "poly3",
        law: str = "paper",
        law_options: dict[str, Any] | None = None,
        independent: Sequence[int] | None = None,
        tangential_feedforward: float = 0.0,
    ) -> None:
        n, m = constraint.n, constraint.m
        self.tangential_feedforward = check_feedforward_gain(tangential_feedforward)
        raw = Cycle(np.asarray(points, float), np.asarray(durations, float))
        if raw.n != n:
            raise ConfigError(f"each point must have {n} joint values, got {raw.n}", field="cycle.points")
        chi = np.asarray(forces, dtype=float)
        if chi.ndim == 1 and m == 1:
            chi = chi[:, None]
        if chi.shape != (raw.r, m) or not np.all(np.isfinite(chi)):
            raise ConfigError(f"forces must be {raw.r} finite vectors of {m} normal forces [N], got shape "
                              f"{chi.shape}", field="cycle.forces")
        self.constraint = constraint
        for k, q in enumerate(raw.points):  # refuse a surface model with ∂ṽ/∂q rank-deficient
            jac = constraint.jacobian(q)
            sv = np.linalg.svd(jac, compute_uv=False)
            if sv[-1] <= 1e-9 * max(1.0, float(np.abs(jac).max(initial=0.0))) or sv[-1] < 1e-12:
                raise ConstraintError(
                    f"the surface model {constraint.name} makes G̃ = [∂s̃/∂ζ'; ∂ṽ/∂q] rank-deficient at point "
                    f"{k + 1}: ∂ṽ/∂q has singular values {sv.tolist()} (the frame cannot move across this "
                    "surface); choose a surface the constrained frame can push on",
                    field="constraint",
                )
        projected = np.array([project(constraint, q, field=f"cycle.points[{k}]") for k, q in enumerate(raw.points)])
        jacs = [constraint.jacobian(q) for q in projected]
        if independent is None:
            ind, _ = choose_partition(jacs)
        else:
            ind = np.array(sorted(int(i) for i in independent), dtype=int)
        self.chart = Chart(constraint, projected[-1], ind)
        for k, (q, jac) in enumerate(zip(projected, jacs, strict=True)):
            cond = self.chart.condition(q)
            if not cond < PARTITION_COND_LIMIT:
                joints = self.chart.independent.tolist()
                raise ConstraintError(f"the partition ζ = q{joints} (0-based) is ill-conditioned at point {k + 1} "
                                      f"(cond J_D = {cond:.3g}); give other independent joints",
                                      field="constraint.independent")
            check_G(self.chart.tangent_from_jacobian(jac), jac, what="G̃", field="constraint")
        self.joint_points = projected
        self.forces = chi
        self.durations = raw.durations
        p = n - m
        stacked = np.hstack([projected[:, self.chart.independent], chi])
        self.cycle = Cycle(stacked, raw.durations)
        self.slow = hybrid_model(p, m)
        basis_obj = hybrid_basis(p, m) if basis == "poly3" else basis
        self.cyclic = CyclicController(self.cycle, gain=gain, basis=basis_obj, law=law,
                                       slow_model=self.slow, law_options=law_options)

    # ----------------------------------------------------------------- delegation
    @property
    def n(self) -> int:
        """Number of joints."""
        return self.constraint.n

    @property
    def m(self) -> int:
        """Number of constraint rows."""
        return self.constraint.m

    @property
    def independent(self) -> np.ndarray:
        """Joint indices that are ζ."""
        return self.chart.independent

    @property
    def basis(self) -> Basis:
        """The stacked basis (λ_k, μ_k)."""
        return self.cyclic.basis

    @property
    def targets(self) -> np.ndarray:
        """r×N stacked targets [ζ_k^d; 0; 0; χ_k^d]."""
        return self.cyclic.targets

    @property
    def L(self) -> list[np.ndarray]:  # noqa: N802
        """L_k of the stacked model."""
        return self.cyclic.L

    @property
    def P(self) -> list[np.ndarray]:  # noqa: N802
        """P_k of the stacked model (diag(P_k^ζ, Π_k))."""
        return self.cyclic.P

    @property
    def layout(self) -> ErrorLayout:
        """The blocks "tangent" (ρ = [ζ; ζ̇; ζ̈]) and "force" (χ) of the stacked state; ζ for the divergence rule."""
        p = self.n - self.m
        columns = {"tangent": slice(0, 3 * p), "force": slice(3 * p, self.targets.shape[1])}
        return ErrorLayout(("tangent", "force"), columns, slice(0, p), position_label="ζ", true_position=False)

    @property
    def law_name(self) -> str:
        """Name of the update law."""
        return self.cyclic.law_name

    @property
    def gain(self) -> float | np.ndarray:
        """Gain E_k as given."""
        return self.cyclic.gain

    def reset(self, z0: np.ndarray) -> None:
        """Start from the measured stacked slow state at t = 0."""
        self.cyclic.reset(z0)

    def plan(self, k: int, z_start: np.ndarray) -> np.ndarray:
        """[w; ω] for interval k from the measured stacked state at its start."""
        return self.cyclic.plan(k, z_start)

    def observe(self, k: int, z_end: np.ndarray) -> None:
        """Feed the measured stacked state at the end of interval k."""
        self.cyclic.observe(k, z_end)

    def slow_radius(self) -> float:
        """Spectral radius of the slow closed loop."""
        return self.cyclic.slow_radius()
