r"""``"pinocchio-ticks"``: our dynamics one tick at a time, the reference engine of the servo path.

One ABA call on a model copy whose armature is raised by dt·D solves
(B + dt·D) Δq̇ = dt (τ − D q̇_n − c), then q̇ += Δq̇ and q += dt q̇, exactly the free-arm step
of the ideal plant (its Python step), here one tick at a time under a servo. On it, the servo
path reproduces the ideal plant's run (tested): the proof that the per-tick API suffices.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np
import pinocchio as pin

from ...errors import ConfigError
from ...robot import Robot
from .base import Engine
from .contact import PlaneContact
from .ticked import TickPlant

__all__ = ["PinocchioEngine", "PinocchioTickPlant"]


class PinocchioEngine(Engine):
    """A robot on Pinocchio dynamics, advanced with the nominal tick ``dt`` [s].

    A step of another length rebuilds the armature (a jittered tick costs one model copy).
    """

    name = "pinocchio-ticks"

    def __init__(self, robot: Robot, *, damping, dt: float) -> None:
        self.robot, self.n = robot, robot.nv
        self.damping = np.broadcast_to(np.asarray(damping, float), (self.n,)).copy()
        if not np.all(np.isfinite(self.damping)) or np.any(self.damping < 0):
            raise ConfigError("damping must be finite and >= 0 N m s/rad", field="plant.damping")
        self._models: dict[float, tuple[pin.Model, pin.Data]] = {}
        self.dt = float(dt)
        self._model(self.dt)
        self.q, self.v = np.zeros(self.n), np.zeros(self.n)
        self._tau = np.zeros(self.n)

    def _model(self, dt: float) -> tuple[pin.Model, pin.Data]:
        if dt not in self._models:
            if len(self._models) > 64:  # jittered ticks: keep the nominal model, drop the others
                self._models = {self.dt: self._models[self.dt]}
            model = self.robot.simulation_model(dt * self.damping)
            self._models[dt] = (model, model.createData())
        return self._models[dt]

    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        """Put the arm at (q, q̇)."""
        self.q[:], self.v[:] = q, v

    def step(self, tau: np.ndarray, dt: float) -> None:
        """Semi-implicit Euler over ``dt`` [s] under ``tau`` [N m] − D q̇ (D implicit)."""
        model, data = self._model(float(dt))
        np.multiply(self.damping, self.v, out=self._tau)
        np.subtract(tau, self._tau, out=self._tau)
        a = pin.aba(model, data, self.q, self.v, self._tau)
        self.v += dt * a
        self.q += dt * self.v

    def holding_torque(self, q: np.ndarray) -> np.ndarray:
        """c(q, 0) by RNEA [N m]."""
        return self.robot.nonlinear_effects(q, np.zeros(self.n))


class PinocchioTickPlant(TickPlant):
    """Our dynamics driven by the servo tick by tick (free arms; no contact model)."""

    name = "pinocchio-ticks"
    capabilities: ClassVar[frozenset[str]] = frozenset({"free", "ticks", "payload"})
    keys: ClassVar[frozenset[str]] = frozenset({"payload"})

    def engine(self, robot: Robot, *, damping, dt: float, contact: PlaneContact | None = None) -> PinocchioEngine:
        """The per-tick Pinocchio engine (a contact is refused: the rigid surface is the ideal plant's)."""
        if contact is not None:
            raise ConfigError("the pinocchio-ticks engine has no contact model", field="plant")
        return PinocchioEngine(self.arm(robot), damping=damping, dt=dt)
