"""Plants, one contract and one registry: what runs the arm, chosen by name.

    base             the contracts: Plant (a whole run), Engine (one tick), the capabilities
    ideal            "pinocchio": our ideal plant, rigid-body dynamics in our step loops
    ticked           TickPlant and run_ticks: an engine driven by a servo, tick by tick
    pinocchio_ticks  "pinocchio-ticks": our dynamics one tick at a time (the servo path's reference)
    mujoco           "mujoco": MuJoCo's own integrator and its soft plane contact
    drake            "drake": Drake's discrete MultibodyPlant (free arms, and its point contact with a plane)
    engine_model     the URDF every engine loads, and the B(q)/g(q) check at load
    contact          PlaneContact, the geometry and soft-contact settings of a plane contact

:data:`PLANTS` maps each name to its class and :func:`make_plant` is the one place that
chooses. A new plant is one module with a :class:`~.base.Plant` subclass (a
:class:`~.ticked.TickPlant` when an engine is advanced tick by tick), added to
:data:`PLANTS`; the scenario parser and the CLI ask the registry what it can run.
"""

from __future__ import annotations

from ...errors import ConfigError
from .base import CAPABILITIES, Engine, Plant
from .contact import PlaneContact
from .drake import DrakeEngine, DrakePlant
from .ideal import PinocchioPlant
from .mujoco import MuJoCoEngine, MuJoCoPlant
from .pinocchio_ticks import PinocchioEngine, PinocchioTickPlant
from .ticked import TickPlant, run_ticks

__all__ = [
    "CAPABILITIES",
    "PLANTS",
    "DrakeEngine",
    "DrakePlant",
    "Engine",
    "MuJoCoEngine",
    "MuJoCoPlant",
    "PinocchioEngine",
    "PinocchioPlant",
    "PinocchioTickPlant",
    "PlaneContact",
    "Plant",
    "TickPlant",
    "make_plant",
    "run_ticks",
]

#: name -> the plant's class; the first is the default.
PLANTS: dict[str, type[Plant]] = {cls.name: cls for cls in (PinocchioPlant, PinocchioTickPlant, MuJoCoPlant,
                                                             DrakePlant)}


def make_plant(plant: str | Plant) -> Plant:
    """The plant named ``plant`` with its default settings, or ``plant`` itself when it is one.

    Raises:
        ConfigError: an unknown name (the message lists :data:`PLANTS`), or not a plant.
    """
    if isinstance(plant, Plant):
        return plant
    if isinstance(plant, str):
        if plant not in PLANTS:
            raise ConfigError(f"unknown plant {plant!r}; valid: {', '.join(PLANTS)}", field="plant.engine")
        return PLANTS[plant]()
    raise ConfigError(f"must be a plant name ({', '.join(PLANTS)}) or a Plant, got {type(plant).__name__}",
                      field="plant")
