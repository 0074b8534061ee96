r"""Law (10) one tick at a time, for a servo that reads the normal force from a sensor.

Two forms share one contract (:class:`TickLaw`) and one registry (:data:`FORCE_LAWS`):

``"paper"``, :class:`PaperForceLaw`: law (10) as written,

    f = −(1/ε) [ S̃ (ζ̇ − u_ζ) + J̃'(χ − u_χ) ].

Its force term is right for the surface of Section 3, which answers f at once and exactly
(our ideal plant solves it together with the step). On a compliant contact read one tick
late it is not: with r^n = +J̃'χ of (7), a force above u_χ makes law (10) push harder, and a
contact that answers within the step returns the error multiplied by about 1/ε per tick.

``"compliant"``, :class:`CompliantForceLaw`: law (10) rewritten for a compliant contact,

    f = (1/ε) S̃ x − J̃' [ u_χ + k (u_χ − χ) ],   (I + (dt/ε) E_I B⁻¹ S̃) x = u_ζ − ζ̇,

with 0 ≤ k < 1 the force gain (``force_gain``). Two changes, each measured to be needed:

- the force term pushes with u_χ and corrects it by k(u_χ − χ): the one-tick-late loop then
  multiplies a force error by k < 1 per tick instead of 1/ε;
- the tangential damping (1/ε) S̃ ζ̇ is taken at the end of the tick (backward Euler, with
  the arm's inertia B(q)): x accounts for the tangential torque's own effect on ζ̇ within the
  tick (not for that of the other torques). At ε = 1e-3 and
  dt = 1e-3 s, (dt/ε) E_I B⁻¹ S̃ is about 3 on the two-link arm, beyond explicit stability (2).
  MuJoCo's joint damping is implicit but diagonal and S̃ E_I is not.

Both change only what the slow level does not see. As dt → 0, x → u_ζ − ζ̇ and the tangential
term is law (10)'s; the slow system is still ζ̇ = u_ζ. On a rigid surface the normal force is
χ = u_χ + n/(1 + k), with n the normal load of the arm's own motion, gravity and disturbance;
n repeats with the cycle, and the integrators of the update law take it out at the points.

After a fault the servo holds its last torque and adds :meth:`TickLaw.brake`, the damping the
law's plant lacks: (1/ε) q̇ where the plant does not damp, taken at the tick's end for the
compliant law (explicit at ε = dt it would be unstable, as above).

A servo calls :meth:`TickLaw.torque_into` at every tick. The two laws here form the torque in
buffers of their own, with numpy's LAPACK solvers called directly (``np.linalg.solve``'s
wrapper costs more than the 2×2 solve): the same operations in the same order as
:meth:`TickLaw.torque`, so the same bits. What still allocates per tick is the surface's
Jacobian, its chart's S̃ and the inertia B(q): arrays the constraint and robot layers return,
freed within the tick. A law is not thread-safe (its buffers are shared); one servo calls it.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Callable

import numpy as np

from ..checks import is_number
from ..errors import ConfigError
from .hybrid import holding_integrators

try:  # LAPACK's gesv as numpy's own gufuncs, with out=: np.linalg.solve without its wrapper
    from numpy.linalg import _umath_linalg

    def _solve(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> np.ndarray:
        """a⁻¹ b into ``out``: the kernel of ``np.linalg.solve(a, b)``; a singular ``a`` gives NaN (no error)."""
        return (_umath_linalg.solve1 if b.ndim == 1 else _umath_linalg.solve)(a, b, signature="dd->d", out=out)
except ImportError:  # pragma: no cover - a numpy without the module
    def _solve(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> np.ndarray:
        """a⁻¹ b into ``out``."""
        out[...] = np.linalg.solve(a, b)
        return out

__all__ = ["FORCE_LAWS", "CompliantForceLaw", "PaperForceLaw", "TickLaw", "check_force_law", "make_force_law"]


class TickLaw(ABC):
    """One tick of law (10): the torque from the joint state, the force reading and u_ζ, u_χ.

    Attributes:
        name: the registry name.
        plant_damps: the plant must damp every joint by (1/ε) q̇ itself (the servo returns the rest).
        gain: 1/ε [N m s/rad].
    """

    name: str
    plant_damps: bool
    gain: float

    @abstractmethod
    def start(self, q: np.ndarray, qdot: np.ndarray, f_hold: np.ndarray,
              chi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(u_ζ [rad/s], u_χ [N]) such that the law delivers ``f_hold`` [N m] at (q, q̇) with force χ [N]."""

    @abstractmethod
    def torque(self, q: np.ndarray, qdot: np.ndarray, u_zeta: np.ndarray, u_chi: np.ndarray,
               chi: np.ndarray) -> np.ndarray:
        """The joint torque f [N m] of the tick (n,)."""

    def torque_into(self, out: np.ndarray, q: np.ndarray, qdot: np.ndarray, u_zeta: np.ndarray,
                    u_chi: np.ndarray, chi: np.ndarray) -> np.ndarray:
        """:meth:`torque` written into ``out`` (n,) [N m], the form a servo calls every tick; returns ``out``.

        This default copies :meth:`torque`'s array; the laws here override it to allocate less.
        """
        out[...] = self.torque(q, qdot, u_zeta, u_chi, chi)
        return out

    def brake(self, q: np.ndarray, qdot: np.ndarray) -> np.ndarray:
        """The damping torque [N m] added to a held torque after a fault: −(1/ε) q̇ unless the plant damps."""
        return np.zeros_like(qdot) if self.plant_damps else -self.gain * qdot


class PaperForceLaw(TickLaw):
    """Law (10) as written, with the measured force.

    Args:
        surface: the surface model ṽ (``jacobian(q)`` gives J̃, m×n).
        chart: its chart s̃ (``tangent_from_jacobian(J̃)`` gives S̃, n×p; ``independent`` the ζ joints).
        eps: ε of law (10).
        damping_in_plant: the plant damps every joint by (1/ε) q̇; the law returns the rest,
            (1/ε)(q̇ − S̃ q̇_I), which is zero on the surface.
    """

    name = "paper"

    def __init__(self, surface, chart, *, eps: float, damping_in_plant: bool = True) -> None:
        self.surface, self.chart = surface, chart
        self.eps, self.gain = float(eps), 1.0 / float(eps)
        self.plant_damps = bool(damping_in_plant)
        self._buffers = _Buffers(surface, chart)

    def start(self, q, qdot, f_hold, chi):
        """Solves (1/ε)[S̃ (u_ζ − ζ̇) + J̃'(u_χ − χ)] = f_hold: law (10) on the arm, whoever damps."""
        jt = self.surface.jacobian(q)
        s = self.chart.tangent_from_jacobian(jt)
        return holding_integrators(self.eps, f_hold, s, jt, chi, qdot[self.chart.independent])

    def torque(self, q, qdot, u_zeta, u_chi, chi):
        """(1/ε)[S̃ (u_ζ − ζ̇) + J̃'(u_χ − χ)] [N m], plus (1/ε) q̇ when the plant takes it off again."""
        jt = self.surface.jacobian(q)
        s = self.chart.tangent_from_jacobian(jt)
        f = s @ (u_zeta - qdot[self.chart.independent]) + jt.T @ (u_chi - chi)
        if self.plant_damps:
            f += qdot
        f *= self.gain
        return f

    def torque_into(self, out, q, qdot, u_zeta, u_chi, chi):
        """:meth:`torque` into ``out``, through the law's buffers (the same operations, in the same order)."""
        buf = self._buffers
        jt = self.surface.jacobian(q)
        s = self.chart.tangent_from_jacobian(jt)
        qdot.take(self.chart.independent, out=buf.zeta_dot, mode="clip")
        np.subtract(u_zeta, buf.zeta_dot, out=buf.tangent)
        np.matmul(s, buf.tangent, out=buf.sx)
        np.subtract(u_chi, chi, out=buf.force)
        np.matmul(jt.T, buf.force, out=buf.normal)
        np.add(buf.sx, buf.normal, out=out)
        if self.plant_damps:
            out += qdot
        out *= self.gain
        return out


class CompliantForceLaw(TickLaw):
    """Law (10) for a compliant contact read one tick late (see the module docstring).

    Args:
        surface, chart: as for :class:`PaperForceLaw`.
        eps: ε of law (10).
        dt: the tick [s] over which the tangential damping is taken at the tick's end (0: explicit).
        inertia: B(q) [kg m²], the arm's inertia matrix (e.g. ``Robot.mass_matrix``).
        force_gain: k ≥ 0, the correction of the pushed force by the reading; stable below 1
            (the servo's configuration refuses 1 and more, see :func:`check_force_law`).
    """

    name = "compliant"
    plant_damps = False

    def __init__(self, surface, chart, *, eps: float, dt: float,
                 inertia: Callable[[np.ndarray], np.ndarray] | None, force_gain: float = 0.0) -> None:
        if not callable(inertia):
            raise ConfigError("the compliant law needs the arm's inertia B(q), a callable of q", field="inertia")
        self.surface, self.chart = surface, chart
        self.gain, self.dt, self.k = 1.0 / float(eps), float(dt), _force_gain(force_gain, stable_only=False)
        self.inertia = inertia
        self._buffers = _Buffers(surface, chart)

    def _tangent(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(J̃, S̃, I + (dt/ε) E_I B⁻¹ S̃) at q."""
        jt = self.surface.jacobian(q)
        s = self.chart.tangent_from_jacobian(jt)
        bs = np.linalg.solve(self.inertia(q), s)[self.chart.independent]
        return jt, s, np.eye(s.shape[1]) + (self.dt * self.gain) * bs

    def start(self, q, qdot, f_hold, chi):
        """Solves (1/ε) S̃ x − J̃'[(1 + k) u_χ − k χ] = f_hold, then u_ζ = ζ̇ + (I + (dt/ε) E_I B⁻¹ S̃) x."""
        jt, s, mat = self._tangent(q)
        k, p = self.k, s.shape[1]
        sol = np.linalg.solve(np.hstack([self.gain * s, -(1.0 + k) * jt.T]), f_hold - k * (jt.T @ chi))
        return qdot[self.chart.independent] + mat @ sol[:p], sol[p:]

    def torque(self, q, qdot, u_zeta, u_chi, chi):
        """(1/ε) S̃ x − J̃'[u_χ + k (u_χ − χ)] [N m], x from the tangential damping at the tick's end."""
        jt, s, mat = self._tangent(q)
        x = np.linalg.solve(mat, u_zeta - qdot[self.chart.independent])
        return self.gain * (s @ x) - jt.T @ (u_chi + self.k * (u_chi - chi))

    def torque_into(self, out, q, qdot, u_zeta, u_chi, chi):
        """:meth:`torque` into ``out``, through the law's buffers (the same operations, in the same order).

        A singular I + (dt/ε) E_I B⁻¹ S̃ gives NaN here, where :meth:`torque` raises LinAlgError.
        """
        buf = self._buffers
        jt = self.surface.jacobian(q)
        s = self.chart.tangent_from_jacobian(jt)
        _solve(self.inertia(q), s, buf.b_inv_s)
        buf.b_inv_s.take(self.chart.independent, axis=0, out=buf.mat, mode="clip")
        buf.mat *= self.dt * self.gain
        buf.mat += buf.eye
        qdot.take(self.chart.independent, out=buf.zeta_dot, mode="clip")
        np.subtract(u_zeta, buf.zeta_dot, out=buf.tangent)
        _solve(buf.mat, buf.tangent, buf.x)
        np.matmul(s, buf.x, out=buf.sx)
        buf.sx *= self.gain
        np.subtract(u_chi, chi, out=buf.force)
        buf.force *= self.k
        np.add(u_chi, buf.force, out=buf.force)
        np.matmul(jt.T, buf.force, out=buf.normal)
        return np.subtract(buf.sx, buf.normal, out=out)

    def brake(self, q, qdot):
        """−(1/ε) q̇⁺ with q̇⁺ = (I + (dt/ε) B⁻¹)⁻¹ q̇, the velocity at the tick's end under that damping alone."""
        b = self.inertia(q)
        return -self.gain * np.linalg.solve(b + (self.dt * self.gain) * np.eye(b.shape[0]), b @ qdot)


class _Buffers:
    """A tick law's scratch arrays, sized from the surface (n joints, m rows) and its chart (p = n − m tangents)."""

    def __init__(self, surface, chart) -> None:
        n, m = int(surface.n), int(surface.m)
        p = len(chart.independent)
        self.zeta_dot, self.tangent, self.x = np.zeros(p), np.zeros(p), np.zeros(p)
        self.b_inv_s, self.mat, self.eye = np.zeros((n, p)), np.zeros((p, p)), np.eye(p)
        self.sx, self.normal, self.force = np.zeros(n), np.zeros(n), np.zeros(m)


#: The tick laws by name: ``[plant] force_law``.
FORCE_LAWS: dict[str, type[TickLaw]] = {"paper": PaperForceLaw, "compliant": CompliantForceLaw}


def _force_gain(k, *, stable_only: bool = True) -> float:
    """k as a float: a number ≥ 0, and below 1 (the one-tick-late loop's stability) if ``stable_only``."""
    number = is_number(k) and np.isfinite(k) and k >= 0
    if not number or (stable_only and k >= 1):
        raise ConfigError(f"must be a number in [0, 1), got {k!r} (from 1 on, a force error read one tick late "
                          "grows)" if stable_only else f"must be a number >= 0, got {k!r}", field="plant.force_gain")
    return float(k)


def check_force_law(name, force_gain=0.0) -> tuple[str, float]:
    """(name, k) of a tick law, checked: a name of :data:`FORCE_LAWS`, and k in [0, 1) for the compliant law."""
    if not isinstance(name, str) or name not in FORCE_LAWS:
        raise ConfigError(f"unknown force law {name!r}; valid: {', '.join(FORCE_LAWS)}", field="plant.force_law")
    k = _force_gain(force_gain)
    if name == "paper" and k:
        raise ConfigError("the paper's law (10) has no force gain (its gain on χ is 1/ε)", field="plant.force_gain")
    return name, k


def make_force_law(name: str, surface, chart, *, eps: float, dt: float, damping_in_plant: bool | None = None,
                   inertia: Callable[[np.ndarray], np.ndarray] | None = None, force_gain: float = 0.0) -> TickLaw:
    """The tick law ``name`` of :data:`FORCE_LAWS`; ``damping_in_plant`` None takes the law's own choice."""
    name, k = check_force_law(name, force_gain)
    if name == "paper":
        if inertia is not None:
            raise ConfigError("the paper's law (10) uses no inertia", field="inertia")
        return PaperForceLaw(surface, chart, eps=eps, damping_in_plant=True if damping_in_plant is None
                        else damping_in_plant)
    if damping_in_plant:
        raise ConfigError("the compliant law damps the tangent itself; the plant must not damp the joints",
                          field="damping_in_plant")
    return CompliantForceLaw(surface, chart, eps=eps, dt=dt, inertia=inertia, force_gain=k)
