"""Plants a servo loop drives tick by tick: ours on Pinocchio, and MuJoCo (an engine we do not own).

    base       the Plant contract: reset, step(τ, dt), the state, the holding torque
    pinocchio  semi-implicit Euler on Pinocchio's ABA, the damping −D q̇ implicit
    mujoco     MuJoCo's own integrator, the damping as its implicit joint damping

:data:`PLANTS` maps the ``[plant] engine`` names to their classes; :func:`make_plant` is the
one place that builds them (it imports MuJoCo only when asked for it).
"""

from __future__ import annotations

from ...errors import ConfigError
from .base import Plant
from .pinocchio import PinocchioPlant

__all__ = ["ENGINES", "PinocchioPlant", "Plant", "make_plant"]

#: The engines a scenario's ``[plant] engine`` may name.
ENGINES = ("pinocchio", "mujoco")


def make_plant(engine: str, robot, *, damping, dt: float, **options) -> Plant:
    """The plant ``engine`` for ``robot`` with the velocity loop −D q̇ (``damping`` [N m s/rad]) in it.

    Raises:
        ConfigError: an unknown engine, MuJoCo not installed, or options the engine does not take.
    """
    if engine == "pinocchio":
        if options:
            raise ConfigError(f"the pinocchio plant takes no options, got {sorted(options)}", field="plant")
        return PinocchioPlant(robot, damping=damping, dt=dt)
    if engine == "mujoco":
        from .mujoco import MuJoCoPlant

        return MuJoCoPlant(robot, damping=damping, dt=dt, **options)
    raise ConfigError(f"unknown engine {engine!r}; valid: {', '.join(ENGINES)}", field="plant.engine")
