r"""The first-order term in ε of the cycle map Λ, from the robot model.

With Section 2's loop f = −(q̇ − η)/ε and (1), B q̈ + c + d = f, the velocity is exactly
q̇ = η − ε (B q̈ + c + d). On the slow manifold q̇ = η + O(ε) and q̈ = η̇ + O(ε), so to
first order

    q̇ = η − ε (h + d),   h(t) = B(q*) η̇* + c(q*, η*) = RNEA(q*, η*, η̇*),

along the slow solution (q*, η*, η̇*) of an interval driven by u = λ(t) w from the start
state x_s = (q_s, η_s, η̇_s):

    q*(t) = q_s + t η_s + t²/2 η̇_s + I₂(t) w,  η*(t) = η_s + t η̇_s + I₁(t) w,  η̇*(t) = η̇_s + I₀(t) w,

with I_j the iterated integrals of λ. The measured slow state at the interval end is then

    z_end = [q*(δ) − ε ∫₀^δ h dt;  η*(δ) − ε h(δ);  η̇*(δ) − ε ḣ(δ⁻) − τ_a u(δ⁻)] + (terms in d),

where τ_a is an optional lag of the acceleration measurement (the simulator's q̈ is the
last step's Δq̇/dt, which lags by τ_a = dt/2). Its Jacobians with respect to x_s and w,
taken at the nominal point of each interval (x_s = z_{k−1}^d, w = w_k⁰), are the corrected
maps L̃_k = L_k + ε L_k^{(1)} and P̃_k = P_k + ε P_k^{(1)}. The disturbance d is unknown; it
enters only as a constant per point, which the law's integrators absorb.

The end state is evaluated with RNEA through :class:`~cyclic_arm.robot.Robot` (∫h by
Gauss–Legendre quadrature, ḣ(δ⁻) by a one-sided three-point difference in time), and its
Jacobians by the chain rule through the same expression (:func:`end_state_jacobians`):
the state (q*, η*, η̇*) is affine in (x_s, w), so ∂h/∂x_s and ∂h/∂w at each node follow
from RNEA's analytic derivatives ∂τ/∂q, ∂τ/∂q̇ and ∂τ/∂q̈ = B(q) there
(:meth:`~cyclic_arm.robot.Robot.inverse_dynamics_derivatives`). That is one derivative pass per
node and interval, where central differences take 4N end states of an N-dimensional slow
state (on a 48-joint arm, about 12 000 RNEA calls per interval), and it carries no
difference step's rounding. The first-order plant of
:func:`~cyclic_arm.control.epsilon_limit.first_order_plant` takes them so; the ``eps-corrected``
law's own maps keep the central differences by default (``derivatives`` of :func:`corrected_maps`).
"""

from __future__ import annotations

import numpy as np

from ..checks import nonnegative_number, positive_number
from ..cycle import Cycle
from ..errors import ConfigError
from ..robot import Robot
from ..slow.basis import Basis, gauss_nodes, iterated_integrals
from .cyclic import CyclicController

__all__ = [
    "corrected_maps",
    "corrected_maps_at",
    "end_state_jacobians",
    "first_order_end_state",
    "first_order_end_states",
]

_TRIPLE = ("position", "velocity", "acceleration")

#: Largest ``scale`` of the first-order term [1]. With the term scaled by s, the corrected map
#: is off by |1 − s|·εL⁽¹⁾ to first order; beyond s = 2 that is more than the uncorrected map's
#: εL⁽¹⁾ (s = 0), so a larger scale can only make the law worse than no correction.
MAX_SCALE = 2.0


class _Interval:
    """Precomputed integrals of λ on one interval of length δ [s]."""

    def __init__(self, basis: Basis, delta: float, panels: int, tau: float) -> None:
        self.delta = float(delta)
        self.nodes, self.weights = gauss_nodes(0.0, self.delta, panels)
        self.I = [iterated_integrals(basis, self.delta, self.nodes, j) for j in range(3)]
        self.tau = float(tau)
        ends = self.delta - self.tau * np.arange(3.0)
        self.I_end = [iterated_integrals(basis, self.delta, ends, j) for j in range(3)]
        self.lam_end = basis(self.delta, self.delta)

        self._w: bytes | None = None
        self._products: tuple[list[np.ndarray], list[np.ndarray]] = ([], [])

    def products(self, w: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """([I_j w at the nodes], [I_j w at the ends]) for j = 0, 1, 2, kept for the last ``w``.

        The Jacobian in the start state varies x with w fixed: 2N end states share one w.
        """
        key = np.asarray(w, float).tobytes()
        if key != self._w:
            self._products = ([i @ w for i in self.I], [i @ w for i in self.I_end])
            self._w = key
        return self._products

    @staticmethod
    def state(t: np.ndarray, iw: list[np.ndarray], xs: np.ndarray, n: int):
        """q, q̇, q̈ at times ``t`` from the start state ``xs`` and the products ``iw`` = [I_j w]."""
        qs, vs, acs = xs[:n], xs[n : 2 * n], xs[2 * n :]
        t = t[:, None]
        q = qs + t * vs + 0.5 * t**2 * acs + iw[2]
        v = vs + t * acs + iw[1]
        a = acs + iw[0]
        return q, v, a


def first_order_end_state(
    robot: Robot, iv: _Interval, xs: np.ndarray, w: np.ndarray, eps: float, accel_lag: float = 0.0
) -> np.ndarray:
    """Measured z at the interval end to first order in ε (disturbance left out).

    Args:
        robot: the robot model.
        iv: precomputed integrals of the interval.
        xs: start state (q_s [rad], η_s [rad/s], η̇_s [rad/s²]), shape (3n,).
        w: the interval's control parameters.
        eps: ε of the high-gain loop.
        accel_lag: lag τ_a of the acceleration measurement [s].
    """
    return first_order_end_states(robot, iv, xs, w, (eps,), accel_lag)[0]


def first_order_end_states(
    robot: Robot, iv: _Interval, xs: np.ndarray, w: np.ndarray, eps: tuple[float, ...], accel_lag: float = 0.0
) -> list[np.ndarray]:
    """:func:`first_order_end_state` at each ε of ``eps``, from one pass of RNEA (its terms do not depend on ε)."""
    n = robot.nv
    iw, iw_end = iv.products(w)
    q, v, a = _Interval.state(iv.nodes, iw, xs, n)
    h_int = sum(wt * robot.inverse_dynamics(qi, vi, ai) for wt, qi, vi, ai in zip(iv.weights, q, v, a, strict=True))
    qe, ve, ae = _Interval.state(iv.delta - iv.tau * np.arange(3.0), iw_end, xs, n)
    h = [robot.inverse_dynamics(qe[j], ve[j], ae[j]) for j in range(3)]
    h_dot = (3.0 * h[0] - 4.0 * h[1] + h[2]) / (2.0 * iv.tau)
    u_end = iv.lam_end @ w
    return [np.concatenate([qe[0] - e * h_int, ve[0] - e * h[0], ae[0] - e * h_dot - accel_lag * u_end]) for e in eps]


def end_state_jacobians(
    robot: Robot, iv: _Interval, xs: np.ndarray, w: np.ndarray, accel_lag: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Jacobians of :func:`first_order_end_states`' z = z⁰ − ε z⁽¹⁾ in x_s and w, at (``xs``, ``w``).

    z⁰ (the slow end state and the lag term τ_a u(δ⁻)) is affine in (x_s, w); z⁽¹⁾ = [∫h; h(δ);
    ḣ(δ⁻)] is differentiated through RNEA's analytic derivatives at the nodes and the three end
    times, by the chain rule through q*, η*, η̇*, which are affine in (x_s, w).

    Args:
        robot: the robot model.
        iv: precomputed integrals of the interval.
        xs: start state (q_s [rad], η_s [rad/s], η̇_s [rad/s²]), shape (3n,).
        w: the interval's control parameters, shape (p,).
        accel_lag: lag τ_a of the acceleration measurement [s].

    Returns:
        (∂z⁰/∂x_s, ∂z⁰/∂w, ∂z⁽¹⁾/∂x_s, ∂z⁽¹⁾/∂w), of shapes (3n, 3n), (3n, p), (3n, 3n), (3n, p):
        the end state's Jacobians at ε are ∂z⁰ − ε ∂z⁽¹⁾.
    """
    n = robot.nv
    iw, iw_end = iv.products(w)
    ends = iv.delta - iv.tau * np.arange(3.0)
    q, v, a = _Interval.state(iv.nodes, iw, xs, n)
    qe, ve, ae = _Interval.state(ends, iw_end, xs, n)
    parts = [
        robot.inverse_dynamics_derivatives(qi, vi, ai)
        for qi, vi, ai in zip(np.vstack([q, qe]), np.vstack([v, ve]), np.vstack([a, ae]), strict=True)
    ]
    dq, dv, da = (np.array(m) for m in zip(*parts, strict=True))  # (T, n, n) each, T = nodes + 3 ends
    t = np.concatenate([iv.nodes, ends])[:, None, None]
    # q* = q_s + t η_s + t²/2 η̇_s + I₂ w, η* = η_s + t η̇_s + I₁ w, η̇* = η̇_s + I₀ w
    gx = np.concatenate([dq, t * dq + dv, 0.5 * t**2 * dq + t * dv + da], axis=2)
    big = [np.concatenate([iv.I[j], iv.I_end[j]]) for j in range(3)]
    gw = dq @ big[2] + dv @ big[1] + da @ big[0]
    m = iv.nodes.size
    slope = np.array([3.0, -4.0, 1.0]) / (2.0 * iv.tau)  # ḣ(δ⁻) from h at δ, δ − τ, δ − 2τ

    def rows(g: np.ndarray) -> np.ndarray:
        return np.concatenate([np.tensordot(iv.weights, g[:m], 1), g[m], np.tensordot(slope, g[m:], 1)])

    eye, zero, dl = np.eye(n), np.zeros((n, n)), iv.delta
    lin_x = np.block([[eye, dl * eye, 0.5 * dl**2 * eye], [zero, eye, dl * eye], [zero, zero, eye]])
    lin_w = np.concatenate([iv.I_end[2][0], iv.I_end[1][0], iv.I_end[0][0] - accel_lag * iv.lam_end])
    return lin_x, lin_w, rows(gx), rows(gw)


def _central_jacobians(
    robot: Robot, iv: _Interval, xs: np.ndarray, w: np.ndarray, eps: tuple[float, ...], accel_lag: float, step: float
) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The end state's Jacobians in x_s and in w at each ε of ``eps``, by central differences at ``step``."""
    size = xs.size

    def end(x: np.ndarray, u: np.ndarray) -> list[np.ndarray]:
        return first_order_end_states(robot, iv, x, u, eps, accel_lag)

    jx = [np.zeros((size, size)) for _ in eps]
    jw = [np.zeros((size, size)) for _ in eps]
    for i in range(size):
        e = np.zeros(size)
        e[i] = step
        for j, (plus, minus) in enumerate(zip(end(xs + e, w), end(xs - e, w), strict=True)):
            jx[j][:, i] = (plus - minus) / (2 * step)
        for j, (plus, minus) in enumerate(zip(end(xs, w + e), end(xs, w - e), strict=True)):
            jw[j][:, i] = (plus - minus) / (2 * step)
    return jx, jw


def corrected_maps(
    robot: Robot,
    cycle: Cycle,
    eps: float,
    *,
    basis: str | Basis = "poly3",
    scale: float = 1.0,
    form: str = "linear",
    accel_lag: float = 0.0,
    panels: int = 4,
    derivatives: str = "central",
    step: float = 1e-6,
) -> dict[str, list[np.ndarray]]:
    r"""Corrected maps L̃_k, P̃_k for the ``eps-corrected`` law, as its options ``{"L", "P"}``.

    :func:`corrected_maps_at` gives them at several ε from one pass of RNEA.

    Args:
        robot: the robot model (the plant's, or an approximation of it).
        cycle: the cycle (points q_k^d [rad], durations δ_k [s]).
        eps: ε of the high-gain loop.
        basis: the control basis (as for :class:`~cyclic_arm.controller.CyclicController`).
        scale: fraction of the first-order term to apply, in [0, :data:`MAX_SCALE`] (1 = the full
            first-order term).
        form: ``"linear"``: L̃ = L + εL⁽¹⁾, P̃ = P + εP⁽¹⁾ (the truncated series);
            ``"pade"``: the [0/1] Padé resummation of the same first-order term,
            P̃ = P (I − εP⁻¹P⁽¹⁾)⁻¹ and L̃ = (I − εL⁽¹⁾L⁻¹)⁻¹ L, which agrees to first order
            and does not overshoot when ε‖P⁻¹P⁽¹⁾‖ is not small (a lag 1/(1 + εBs) is
            of this form). Neither needs more of the model than the first-order term.
        accel_lag: lag of the acceleration measurement [s] (dt/2 for the simulator's q̈).
        panels: Gauss–Legendre panels for ∫h.
        derivatives: how the end state's Jacobians are taken: ``"central"``, by central
            differences at ``step``; ``"analytic"``, by :func:`end_state_jacobians`, exact to rounding
            and one RNEA derivative pass per node (about 4N times fewer evaluations). The law's maps
            keep the central differences by default: their rounding (up to about 1e-6 relative at
            ε = 1e-3, in the rows of ḣ(δ⁻)) is what every recorded eps-corrected run used, and
            ``eps = "auto"`` for this law compares radii near zero that this rounding sets.
        step: the central-difference step.

    Raises:
        ConfigError: a non-positive ε, a scale outside [0, 2], a negative lag, an unknown form, or a
            robot/cycle mismatch.
    """
    return corrected_maps_at(
        robot,
        cycle,
        (eps,),
        basis=basis,
        scale=scale,
        form=form,
        accel_lag=accel_lag,
        panels=panels,
        derivatives=derivatives,
        step=step,
    )[0]


def corrected_maps_at(
    robot: Robot,
    cycle: Cycle,
    eps: tuple[float, ...],
    *,
    basis: str | Basis = "poly3",
    scale: float = 1.0,
    form: str = "linear",
    accel_lag: float = 0.0,
    panels: int = 4,
    derivatives: str = "central",
    step: float = 1e-6,
) -> list[dict[str, list[np.ndarray]]]:
    """:func:`corrected_maps` at each ε of ``eps``: the same numbers, with the RNEA terms computed once."""
    if form not in ("linear", "pade"):
        raise ConfigError(f"unknown form {form!r}; valid: linear, pade", field="controller.options.form")
    if derivatives not in ("central", "analytic"):
        raise ConfigError(f"unknown derivatives {derivatives!r}; valid: central, analytic", field="derivatives")
    for e in eps:
        positive_number(e, "controller.eps")
    if not (np.isfinite(scale) and 0 <= scale <= MAX_SCALE):
        raise ConfigError(
            f"must be in [0, {MAX_SCALE:g}] (a fraction of the first-order term: 0 is no correction, "
            f"1 the full term; beyond {MAX_SCALE:g} the maps are further off than with none), got {scale}",
            field="controller.options.scale",
        )
    nonnegative_number(accel_lag, "controller.options.accel_lag", unit="s")
    if cycle.n != robot.nv:
        raise ConfigError(f"each point must have {robot.nv} joint values, got {cycle.n}", field="cycle.points")
    ref = CyclicController(cycle, basis=basis)
    if ref.slow.blocks != _TRIPLE:
        raise ConfigError("the ε-correction is derived for Section 2's triple integrator", field="controller")
    d = ref.design
    w0 = d.nominal_controls()
    out = [{"L": [], "P": []} for _ in eps]
    cache: dict[float, _Interval] = {}
    for k in range(d.r):
        delta = float(cycle.durations[k])
        if delta not in cache:
            cache[delta] = _Interval(ref.basis, delta, panels, tau=min(1e-4, delta / 100))
        if derivatives == "analytic":
            lin_x, lin_w, hx, hw = end_state_jacobians(robot, cache[delta], d.targets[k - 1], w0[k], accel_lag)
            jx = [lin_x - e * hx for e in eps]
            jw = [lin_w - e * hw for e in eps]
        else:
            jx, jw = _central_jacobians(robot, cache[delta], d.targets[k - 1], w0[k], tuple(eps), accel_lag, step)
        for j in range(len(eps)):
            dl, dp = scale * (jx[j] - d.L[k]), scale * (jw[j] - d.P[k])  # ε L⁽¹⁾, ε P⁽¹⁾
            if form == "linear":
                out[j]["L"].append(d.L[k] + dl)
                out[j]["P"].append(d.P[k] + dp)
            else:
                eye = np.eye(d.N)
                out[j]["L"].append(np.linalg.solve(eye - dl @ np.linalg.inv(d.L[k]), d.L[k]))
                out[j]["P"].append(d.P[k] @ np.linalg.inv(eye - np.linalg.solve(d.P[k], dp)))
    return out
