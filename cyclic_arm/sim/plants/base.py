"""The plant contracts: a :class:`Plant` runs a whole run; an :class:`Engine` is advanced one tick at a time.

A plant never knows which controller drives it: it takes torques and gives back
measurements. Every plant takes the same checked :class:`~cyclic_arm.sim.run.Run` and returns
the same :class:`~cyclic_arm.results.Results`; it declares what it can run
(:data:`CAPABILITIES`) and refuses, in one line, what it cannot (:meth:`Plant.refusal`).

Our own plant (``"pinocchio"``) runs whole intervals in its step loops. A plant we do not own
runs the other way round, as a real arm does: an :class:`Engine` (MuJoCo, our per-tick
Pinocchio integrator, or a user's hardware) is advanced tick by tick under the torque a servo
(:class:`~cyclic_arm.sim.servo.Servo`) computes from its measurements. The engine realises the
inner loop's velocity feedback −D q̇ itself (implicitly, so that the stiff loop D = I/ε is
stable at dt = 1e-3 s) and, on a contact, reads the normal force as a sensor would.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import TYPE_CHECKING, Any, ClassVar

import numpy as np

from ...errors import ConfigError
from ...robot import Robot
from ...robot.payload import Payload, with_payload

if TYPE_CHECKING:
    from ...results import Results
    from ..run import Run
    from .contact import PlaneContact

__all__ = ["CAPABILITIES", "Engine", "Plant"]

#: What a plant may declare it can run.
CAPABILITIES = {
    "free": "free arms (Section 2)",
    "surface": "arms on a rigid surface of any kind, the force loop solved with the step (Section 3)",
    "plane-contact": "arms on a compliant plane contact whose normal force is read one tick late",
    "inner-loops": "any inner loop: the PD loop of Section 4, encoder measurements ([sensors])",
    "step-loops": "the choice of our step loops ([simulation] step)",
    "tangential": "a tangential reaction of the surface ([constraint] friction)",
    "tangential-reading": "the tangential contact force read at the tool, fed forward by law (10) "
                          "([controller] tangential_feedforward)",
    "payload": "a payload the controller's model does not know ([plant] payload)",
    "ticks": "jittered and missed ticks of a servo loop",
}


class Plant(ABC):
    """A plant that runs a whole run: a member of :data:`~cyclic_arm.sim.plants.PLANTS`.

    A plant is built with its own settings (a contact, a payload, …) and takes any number of
    runs. Subclasses set :attr:`name`, :attr:`capabilities` and :attr:`keys`, and implement
    :meth:`run`.

    Attributes:
        name: the registry name (``[plant] engine``, ``meta["plant"]``).
        capabilities: what it can run, keys of :data:`CAPABILITIES`.
        keys: the ``[plant]`` keys of a scenario it takes, besides ``engine``.
    """

    name: ClassVar[str]
    capabilities: ClassVar[frozenset[str]]
    keys: ClassVar[frozenset[str]] = frozenset()
    payload: Payload | None = None

    @classmethod
    def can(cls, capability: str) -> bool:
        """Whether the plant declares ``capability``."""
        return capability in cls.capabilities

    def refusal(self, run: Run) -> str | None:
        """Why this plant cannot take ``run`` (one line), or None."""
        name = self.name
        if run.constrained and not (self.can("surface") or self.can("plane-contact")):
            return f"the {name} plant runs free arms only"
        if not run.constrained and not self.can("free"):
            return f"the {name} plant runs constrained arms only"
        if run.constrained and getattr(run.controller, "tangential_feedforward", 0.0) and not (
                self.can("tangential") or self.can("tangential-reading")):
            return (f"the {name} plant reads no tangential reaction at the tool: law (10) would run without the "
                    "controller's tangential_feedforward; it runs on the pinocchio plant")
        if run.inner is not None and not self.can("inner-loops"):
            return (f"the {name} plant runs the high-gain loop of ε only; a given inner loop "
                    f"({type(run.inner).__name__}) runs on the pinocchio plant")
        if run.options.step != "auto" and not self.can("step-loops"):
            return f"[simulation] step chooses our own step loops; the {name} plant steps itself"
        return None

    @abstractmethod
    def run(self, run: Run) -> Results:
        """Run ``run`` on this plant; ``meta["plant"]`` is set by the caller."""

    def arm(self, robot: Robot) -> Robot:
        """The arm as this plant simulates it: ``robot``, carrying the plant's payload when it has one."""
        return robot if self.payload is None else with_payload(robot, self.payload)

    def settings(self) -> dict[str, Any]:
        """The plant's settings for ``Results.meta`` (JSON-able): what makes it differ from the controller's model."""
        return {} if self.payload is None else {"payload": self.payload.summary()}


class Engine(ABC):
    """A simulated (or real) arm advanced one tick at a time: torques in, measurements out.

    Attributes:
        name: the engine's name. n: joints.
        q, v: the current joint positions [rad] and velocities [rad/s].
        contact: the plane the arm touches, or None for a free arm.
    """

    name: ClassVar[str]
    n: int
    q: np.ndarray
    v: np.ndarray
    contact: PlaneContact | None = None

    @abstractmethod
    def reset(self, q: np.ndarray, v: np.ndarray) -> None:
        """Put the arm at (q [rad], q̇ [rad/s])."""

    @abstractmethod
    def step(self, tau: np.ndarray, dt: float) -> None:
        """Advance by ``dt`` [s] under the joint torque ``tau`` [N m] plus the engine's own −D q̇."""

    @abstractmethod
    def holding_torque(self, q: np.ndarray) -> np.ndarray:
        """c(q, 0) [N m] of the engine's own model: the torque that holds the arm at rest at q."""

    def force(self) -> np.ndarray:
        """The normal force χ [N] on the contact, as read after the last step (a force sensor)."""
        raise ConfigError(f"the {self.name} engine has no contact to read a force from", field="plant")

    def tangential(self) -> np.ndarray:
        r"""r̂^t (n,) [N m]: the joint torque of the contact's tangential force in the last step (a force/torque sensor).

        The force the surface exerts on the arm, less its part along the normal n, mapped to the
        joints at the contact point with the state the step started from: J_c(q)' (F − n n'F), the
        sign and joint frame of the surface's r^t on our plant (:mod:`cyclic_arm.constraint.reaction`),
        so that law (10) feeds forward −k r̂^t as there (:mod:`cyclic_arm.inner.tangential`). Zero
        without friction or out of contact. An engine that reads it has a plant declaring
        ``"tangential-reading"``.
        """
        raise ConfigError(f"the {self.name} engine reads no tangential force at the tool", field="plant")
