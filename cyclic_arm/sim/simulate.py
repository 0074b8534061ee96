r"""One run for every plant: :func:`simulate`.

The same call runs a free controller (Section 2) or a constrained one (Section 3) on any plant
of :data:`~cyclic_arm.sim.plants.PLANTS`: the arguments are checked once
(:func:`~.run.prepare_run`), the plant refuses in one line what it cannot run, and every plant
returns the same :class:`~cyclic_arm.results.Results`, with ``meta["plant"]`` naming it.
"""

from __future__ import annotations

from ..disturbance import Disturbance
from ..errors import ConfigError
from ..inner import InnerLoop
from ..results import Results
from ..robot import Robot
from .options import RunOptions
from .plants import Plant, make_plant
from .run import prepare_run

__all__ = ["simulate"]


def simulate(robot: Robot, controller, options: RunOptions | None = None, *, plant: str | Plant = "pinocchio",
             disturbance: Disturbance | None = None, inner: InnerLoop | None = None) -> Results:
    """Run the cycles of ``controller`` on ``robot`` on the plant ``plant``.

    Args:
        robot: the arm, as the controller's model knows it.
        controller: a :class:`~cyclic_arm.control.CyclicController` (free arm) or a
            :class:`~cyclic_arm.control.HybridCycleController` (arm on a surface).
        options: how the run goes (default :class:`~.options.RunOptions`: 40 cycles, ε = 1e-3, dt = 1e-3 s).
        plant: a name of :data:`~cyclic_arm.sim.plants.PLANTS` (``"pinocchio"``, our ideal plant;
            ``"mujoco"``; ``"pinocchio-ticks"``), or a plant with its settings (a surface, a contact,
            a payload the controller does not know, …).
        disturbance: d of (1) [N m]; a :class:`~cyclic_arm.disturbance.PeriodicTorque` without a
            period gets the cycle period T.
        inner: the free arm's inner loop (default the high-gain loop of ε,
            :class:`~cyclic_arm.inner.HighGainLoop`); its slow model must be the controller's.

    Raises:
        ConfigError: a bad argument (named in ``field``), a run over the budget, or a run the
            plant cannot take (field ``plant``).

    Returns:
        Results for the completed cycles (diverged or interrupted runs keep what they completed).
    """
    chosen = make_plant(plant)
    run = prepare_run(robot, controller, options, disturbance=disturbance, inner=inner)
    reason = chosen.refusal(run)
    if reason is not None:
        raise ConfigError(reason, field="plant")
    res = chosen.run(run)
    res.meta["plant"] = chosen.name
    settings = chosen.settings()
    if settings:
        res.meta["plant_settings"] = settings
    return res
