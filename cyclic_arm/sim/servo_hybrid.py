r"""The per-tick API of Section 3: law (10) for an arm on a surface, with a measured normal force.

:class:`HybridServo` is :class:`~.servo.Servo` for the hybrid controller
(:class:`~cyclic_arm.control.HybridCycleController`): every tick the user's loop passes the
joint state and the force sensor's reading χ [N], and gets law (10) in one of its tick forms
(:mod:`cyclic_arm.inner.force_laws`): ``"paper"``,

    f = −(1/ε) [ S̃ (ζ̇ − u_ζ) + J̃'(χ − u_χ) ],

or ``"compliant"``, its form for a compliant contact read one tick late, with J̃ = ∂ṽ/∂q and
S̃ = ∂s̃/∂ζ of the controller's surface model at the tick's q, and u_ζ, u_χ the integrators of
the interval's feed-forward (``HybridHighGainLoop``) taken at t + dt. On a real arm χ is one
tick old: it was measured under the previous torque, whereas the ideal simulator solves the
force loop together with the step.

At an interval end the slow state is y = [ζ; ζ̇; ζ̈; χ] from the tick's q, q̇, the q̈ of the
last ticks' velocities and the force reading.

With the controller's ``tangential_feedforward`` k > 0 each tick also takes the tangential
reading r̂^t [N m] (the joint torque of the tangential contact force a force/torque sensor read
after the previous step, :meth:`~.plants.base.Engine.tangential`) and law (10) returns its torque
less k r̂^t, as on our plant (:mod:`cyclic_arm.inner.tangential`): the reading of step n − 1 fed
forward on step n.

A tick within an interval keeps nothing: the force reading is copied into a buffer and tested
in one pass with the other bounds, u_ζ and u_χ are interpolated in place, and the law writes
its torque into the servo's output (:meth:`~cyclic_arm.inner.force_laws.TickLaw.torque_into`).
The arrays the surface model and the inertia return (J̃, S̃, B(q)) are made and freed within the
tick. Like :class:`~.servo.Servo`, the servo is not thread-safe and what it keeps is bounded.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from ..control.hybrid import HybridCycleController
from ..errors import ConfigError
from ..inner.force_laws import TickLaw, make_force_law
from ..inner.hybrid import HybridHighGainLoop
from .inplace import RowViews, Within
from .servo import _BELOW_ABSURD, _F64, ABSURD, LOG_EVENTS, Servo, Watchdog, _finite

__all__ = ["HybridServo"]


class HybridServo(Servo):
    """Law (10) and the hybrid cycle controller, one call per tick with the measured normal force.

    Its arguments and readings are checked as :class:`~.servo.Servo`'s, the force reading too
    (a non-finite one, or one beyond the watchdog's ``force_limit``, trips the watchdog before
    it can be observed); like it, it is not thread-safe (one loop calls it, and its output is a
    buffer overwritten by the next tick), and its log and per-cycle record are bounded.

    Args:
        controller: the hybrid cycle controller (its ``constraint`` is the model ṽ, its chart s̃).
        inner: law (10)'s integrators, :class:`~cyclic_arm.inner.hybrid.HybridHighGainLoop`.
        dt: the nominal tick [s]; it must divide every δ_k.
        watchdog, accel_window, guard, log_events, record_cycles: as for :class:`~.servo.Servo`; the
            watchdog's ``force_limit`` bounds the force readings.
        force_law: ``"compliant"`` (law (10) for a compliant contact read one tick late, the form a
            real arm needs) or ``"paper"`` (law (10) as written), by name of
            :data:`~cyclic_arm.inner.force_laws.FORCE_LAWS`, or a :class:`~cyclic_arm.inner.force_laws.TickLaw`.
        force_gain: k in [0, 1) of the compliant law.
        inertia: B(q) [kg m²] of the arm, which the compliant law needs (e.g. ``Robot.mass_matrix``).
        damping_in_plant: the plant damps every joint by (1/ε) q̇ and the servo returns the rest of
            law (10) (None: yes for the paper's law; the compliant law damps the tangent itself).
    """

    def __init__(self, controller: HybridCycleController, inner: HybridHighGainLoop, *, dt: float,
                 watchdog: Watchdog | None = None, force_law: str | TickLaw = "compliant", force_gain: float = 0.0,
                 inertia: Callable[[np.ndarray], np.ndarray] | None = None, damping_in_plant: bool | None = None,
                 accel_window: int = 2, guard=None, log_events: int = LOG_EVENTS,
                 record_cycles: int | None = None) -> None:
        if not isinstance(controller, HybridCycleController):
            raise ConfigError(f"must be a HybridCycleController, got {type(controller).__name__}",
                              field="controller")
        if not isinstance(inner, HybridHighGainLoop):
            raise ConfigError(f"must be a HybridHighGainLoop, got {type(inner).__name__}", field="inner")
        p = controller.n - controller.m
        law = force_law if isinstance(force_law, TickLaw) else make_force_law(
            force_law, controller.constraint, controller.chart, eps=inner.eps, dt=dt,
            damping_in_plant=damping_in_plant, inertia=inertia, force_gain=force_gain)
        self._setup(controller, inner, dt=dt, n=controller.n, points=controller.joint_points, watchdog=watchdog,
                    damping_in_plant=law.plant_damps, accel_window=accel_window, guard=guard,
                    log_events=log_events, record_cycles=record_cycles)
        self.m, self.p = controller.m, p
        self.law = law
        self.damping = np.full(self.n, law.gain) if law.plant_damps else np.zeros(self.n)  # the plant's −D q̇
        self._uz = {ns: np.zeros((ns + 1, p)) for ns in set(self.steps)}  # u_ζ at j·dt, j = 0…ns
        self._uc = {ns: np.zeros((ns + 1, self.m)) for ns in set(self.steps)}  # u_χ at j·dt
        # their rows as views made once, and the tick's interpolated values
        self._uz_rows = {ns: RowViews(a).rows for ns, a in self._uz.items()}
        self._uc_rows = {ns: RowViews(a).rows for ns, a in self._uc.items()}
        self._uz_now, self._uc_now = np.zeros(p), np.zeros(self.m)
        self._chi = np.zeros(self.m)
        self._uz_start, self._uc_start = np.zeros(p), np.zeros(self.m)
        self._force_limit = self.watchdog.force_limit
        # a reading within the force limit (below ABSURD without one), NaN never: nothing to trip on
        bound = _BELOW_ABSURD if self._force_limit is None else min(self._force_limit, _BELOW_ABSURD)
        self._chi_ok = Within(self._chi, -bound, bound)
        self._finite_out = Within(self._out, -np.finfo(float).max, np.finfo(float).max)
        #: k of law (10)'s feed-forward of the tangential reading [1] (0: law (10) as written)
        self.tangential_gain = float(getattr(controller, "tangential_feedforward", 0.0))
        self._rt = np.zeros(self.n)  # the tick's tangential reading r̂^t [N m]
        self._ff = np.zeros(self.n)  # −k r̂^t

    def torque(self, t: float, q: np.ndarray, qdot: np.ndarray, *, qddot: np.ndarray | None = None,
               force: np.ndarray | None = None, tangential: np.ndarray | None = None) -> np.ndarray:
        """As :meth:`~.servo.Servo.torque`, with ``tangential`` r̂^t [N m] (n,), the tangential reading.

        ``tangential`` is needed with the controller's ``tangential_feedforward`` k > 0 and refused
        without it; a non-finite reading trips the watchdog.
        """
        if self.tangential_gain:
            self._sense_tangential(t, tangential)
        elif tangential is not None:
            raise ConfigError("the controller's tangential_feedforward is 0: the servo takes no tangential reading",
                              field="tangential")
        return super().torque(t, q, qdot, qddot=qddot, force=force)

    def _sense_tangential(self, t: float, tangential: Any) -> None:
        if tangential is None:
            raise ConfigError(f"the controller feeds forward k = {self.tangential_gain:g} of the tangential reaction: "
                              "each tick needs its reading r^t [N m]", field="tangential")
        if isinstance(tangential, (str, bytes)):
            raise ConfigError(f"must be {self.n} numbers [N m], got {type(tangential).__name__}", field="tangential")
        try:
            rt = np.asarray(tangential, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ConfigError(f"must be {self.n} numbers [N m], got {type(tangential).__name__}",
                              field="tangential") from None
        if rt.shape != (self.n,):
            raise ConfigError(f"must be {self.n} values [N m], got shape {np.shape(tangential)}", field="tangential")
        self._rt[...] = rt
        if self.fault is None and not _finite(rt):
            self._trip(t, f"non-finite torque at t = {t:.4g} s (the tangential reading r^t is not finite or absurd)")

    def _reading(self, force: Any) -> np.ndarray:
        """A force reading as m floats [N]; a wrong type or shape is a ConfigError naming ``force``."""
        if force is None:
            raise ConfigError("a constrained arm's servo needs the measured normal force", field="force")
        if isinstance(force, (str, bytes)):
            raise ConfigError(f"must be {self.m} number(s) [N], got {type(force).__name__} {force!r}", field="force")
        try:
            chi = np.asarray(force, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ConfigError(f"must be {self.m} number(s) [N], got {type(force).__name__}", field="force") from None
        if chi.shape != (self.m,):
            raise ConfigError(f"must be {self.m} value(s) [N], got shape {np.shape(force)}", field="force")
        return chi

    def _sense(self, t: float, force: Any) -> None:
        """Take the tick's force reading; a non-finite one, or one beyond the force limit, trips the watchdog."""
        if type(force) is np.ndarray and force.dtype is _F64 and force.ndim == 1 and len(force) == self.m:
            chi = force  # the caller's float array as it is: the copy below is the only one
        else:
            chi = self._reading(force)
        self._chi[...] = chi
        if self.fault is not None or self._chi_ok():
            return
        if not np.all(np.isfinite(chi)):
            # the law's torque and the measured y would both be non-finite: trip before either is formed
            self._trip(t, f"non-finite torque at t = {t:.4g} s (the force reading χ is not finite)")
            return
        limit = self._force_limit if self._force_limit is not None else (None if _finite(chi) else ABSURD)
        if limit is not None and np.any(np.abs(chi) > limit):
            worst = float(chi[int(np.argmax(np.abs(chi)))])
            what = "the force limit" if limit == self._force_limit else "any arm's"
            self._trip(t, f"force reading χ = {worst:.4g} N at t = {t:.4g} s, beyond {what} ±{limit:g} N")

    # ------------------------------------------------------------------ set-up
    def start(self, q: np.ndarray, qdot: np.ndarray, f_hold: np.ndarray, t: float = 0.0, *,
              force: np.ndarray | None = None) -> np.ndarray:
        """Begin the cycle at time ``t`` [s] from the arm at (q, q̇) pressing with ``force`` χ [N].

        ``f_hold`` [N m] is the torque that holds the arm there (c(q, 0) + d − J'χ on a model,
        or the drive's reading). Law (10)'s integrators start so that it delivers ``f_hold``.
        Returns the measured y = [ζ; ζ̇; ζ̈; χ] at t. ``force`` must be finite and within the
        watchdog's force limit.
        """
        q, qdot, f_hold, t = self._check_start(q, qdot, f_hold, t)
        chi = self._reading(force)
        if not _finite(chi):
            raise ConfigError(f"must be finite and within ±{ABSURD:g} [N], got {chi.tolist()}", field="force")
        if self._force_limit is not None and np.any(np.abs(chi) > self._force_limit):
            raise ConfigError(f"must be within the force limit ±{self._force_limit:g} N, got {chi.tolist()}",
                              field="force")
        self._chi[:] = chi
        self.inner.start_at(*self.law.start(q, qdot, f_hold, self._chi))
        y = self.inner.measure(q, qdot, np.zeros(self.n), self._chi.copy())
        self.core.start(y)
        self._uz_start, self._uc_start = self.inner.u_zeta.copy(), self.inner.u_chi.copy()
        self._begin(qdot, t, y)
        self._hold_from(f_hold + self.damping * qdot, qdot)
        return y

    def _feedforward(self, k: int, w: np.ndarray) -> None:
        ns = self.steps[k]
        uz, uc = self._uz[ns], self._uc[ns]
        uz[0], uc[0] = self._uz_start, self._uc_start
        uz[1:], uc[1:] = self.inner.feedforward(self.controller.basis, float(self.durations[k]), w, self._grid[ns])
        self._uz_start, self._uc_start = uz[-1].copy(), uc[-1].copy()

    def _measure(self, q: np.ndarray, qdot: np.ndarray, qddot: np.ndarray) -> np.ndarray:
        return self.inner.measure(q.copy(), qdot.copy(), qddot, self._chi.copy())

    def _command(self, t: float, q: np.ndarray, qdot: np.ndarray, finite: bool) -> None:
        """Law (10) at the tick's q, q̇ and force reading; after a fault, the last torque and the law's brake."""
        out = self._out
        if self.fault is None and finite:
            ns = self.steps[self.interval]
            j, frac = self._grid_position(t, self._nodes)
            uz, uc = self._uz_now, self._uc_now
            _between(self._uz_rows[ns], j, frac, uz)
            _between(self._uc_rows[ns], j, frac, uc)
            with np.errstate(divide="ignore", invalid="ignore"):  # a singular chart is reported below
                self.law.torque_into(out, q, qdot, uz, uc, self._chi)
            if self.tangential_gain:  # law (10) less k r̂^t, the reading of the previous step
                np.multiply(-self.tangential_gain, self._rt, out=self._ff)
                out += self._ff
            if self._finite_out():
                self._hold[...] = out
                return
            # J̃_D singular at q, or a non-finite force reading
            self._trip(t, f"non-finite torque at t = {t:.4g} s (the surface's chart is singular, or χ is not finite)")
        out[:] = self._hold
        if finite:
            out += self.law.brake(q, qdot)

    # ------------------------------------------------------------------ results
    def _meta(self) -> dict[str, Any]:
        law = self.law
        return {**super()._meta(), "independent_joints": self.controller.independent.tolist(),
                "force_law": law.name, **({"force_gain": law.k} if hasattr(law, "k") else {}),
                **({"tangential_feedforward": self.tangential_gain} if self.tangential_gain else {})}


def _between(rows: list[np.ndarray], j: int, frac: float, out: np.ndarray) -> None:
    """rows[j] + frac (rows[j + 1] − rows[j]) into ``out``, in that order (the bits of the expression)."""
    lo = rows[j]
    np.subtract(rows[j + 1], lo, out=out)
    np.multiply(frac, out, out=out)
    np.add(lo, out, out=out)
