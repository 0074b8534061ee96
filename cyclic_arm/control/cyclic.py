"""The cycle controller: a slow model, a basis and an update law for one cycle.

It knows only the slow level (Sections 2 and 3): the recursion (4) with L_k, P_k, the
lifted form and a law. It never sees Pinocchio; the inner loop and the simulator turn
its w_{h,k} into torques.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from typing import Any

import numpy as np

from ..cycle import Cycle
from ..errors import ConfigError
from ..laws import LAWS, Design, UpdateLaw, slow_radius
from ..slow import Basis, SlowModel, lift, make_basis, triple_integrator
from ..slow.model import check_invertible
from .layout import ErrorLayout

__all__ = ["CyclicController"]


class CyclicController:
    """Cyclic controller for ``cycle`` on a slow model (default: Section 2's triple integrator).

    Args:
        cycle: the points q_k^d and durations δ_k.
        gain: E_k for law (5): a scalar (E = gain·I), an N×N matrix or r of them.
        basis: ``"poly3"``, ``"min-energy"``, ``"legendre[:D]"`` or a :class:`~cyclic_arm.slow.Basis`
            (named bases are built for ``slow_model``).
        law: name in :data:`cyclic_arm.laws.LAWS` (``"paper"``, ``"lifted-lqr"``).
        slow_model: the slow model; default ``triple_integrator(cycle.n)``.
        law_options: extra keyword arguments of the law (e.g. ``use_start_state``).

    Attributes:
        L, P: lists of the r matrices L_k = e^{Aδ_k} and P_k (N×N, state order of the
            slow model, e.g. [q; q̇; q̈]).
        targets: r×N target states z_k^d.
        lifted: the lifted system (Γ, Φ, Ω).
        law: the update law instance.
    """

    def __init__(
        self,
        cycle: Cycle,
        *,
        gain: float | np.ndarray = 0.5,
        basis: str | Basis = "poly3",
        law: str = "paper",
        slow_model: SlowModel | None = None,
        law_options: dict[str, Any] | None = None,
    ) -> None:
        self.cycle = cycle
        self.slow = slow_model if slow_model is not None else triple_integrator(cycle.n)
        if self.slow.n != cycle.n:
            raise ConfigError(
                f"slow model has blocks of {self.slow.n}, the cycle has {cycle.n} joints", field="cycle.points"
            )
        self.basis = make_basis(basis, self.slow.m, A=self.slow.A, V=self.slow.V)
        cache: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        for d in cycle.durations:
            if float(d) not in cache:
                cache[float(d)] = (self.slow.transition(d), self.slow.input_map(d, self.basis))
        self.L = [cache[float(d)][0] for d in cycle.durations]
        self.P = [cache[float(d)][1] for d in cycle.durations]
        self.P_cond = [check_invertible(p, d) for p, d in zip(self.P, cycle.durations, strict=True)]
        self.targets = np.array([self.slow.target(q) for q in cycle.points])
        self.lifted = lift(self.L, self.P)
        self.design = Design(self.targets, tuple(self.L), tuple(self.P), self.lifted)
        if law not in LAWS:
            raise ConfigError(f"unknown law {law!r}; valid: {', '.join(sorted(LAWS))}", field="controller.law")
        if law_options is not None and not (
            isinstance(law_options, Mapping) and all(isinstance(k, str) for k in law_options)
        ):
            raise ConfigError(
                f"must be a mapping of option names to values (e.g. {{'use_start_state': False}}), got "
                f"{type(law_options).__name__} {law_options!r:.60}",
                field="law_options",
            )
        opts = dict(law_options or {})
        if law == "paper":
            opts.setdefault("gain", gain)
        self.law_name = law
        params = inspect.signature(LAWS[law].__init__).parameters
        valid = sorted(k for k, p in params.items() if k not in ("self", "design") and p.kind == p.KEYWORD_ONLY)
        for key in opts:
            if key not in valid:
                raise ConfigError(
                    f"law {law!r} has no option {key!r}; valid options: {', '.join(valid) or 'none'}",
                    field=f"controller.options.{key}",
                )
        self.law: UpdateLaw = LAWS[law](self.design, **opts)
        # the gain the law really uses (laws other than "paper" take theirs from law_options)
        self.gain = opts["gain"] if "gain" in opts else (params["gain"].default if "gain" in params else None)

    @property
    def layout(self) -> ErrorLayout:
        """The error blocks of z (the slow model's blocks, n columns each) and the position columns."""
        return ErrorLayout.equal_blocks(self.slow.blocks, self.cycle.n)

    # --------------------------------------------------------------- law calls
    def reset(self, z0: np.ndarray) -> None:
        """Start a run from the measured slow state z0 at t = 0."""
        self.law.reset(np.asarray(z0, float))

    def plan(self, k: int, z_start: np.ndarray) -> np.ndarray:
        """w_{h,k} for interval k (0-based), from the measured state at its start."""
        return self.law.plan(k, np.asarray(z_start, float))

    def observe(self, k: int, z_end: np.ndarray) -> None:
        """Feed the measured z_{h,k} at the end of interval k."""
        self.law.observe(k, np.asarray(z_end, float))

    # --------------------------------------------------------------- analysis
    def slow_radius(self) -> float:
        """Spectral radius of the slow closed loop (law against recursion (4))."""
        return slow_radius(self.law)
