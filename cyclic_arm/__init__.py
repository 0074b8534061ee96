"""cyclic_arm: cyclic control of robot arms (Lucibello & Panzieri) on Pinocchio.

The public API. Each subpackage is one room of a layer, and each room imports only the
rooms below it; the layer sketch is in docs/architecture.md, and
``tests/contracts/test_layers.py`` holds the code to it.
"""

from .control.cyclic import CyclicController
from .control.hybrid import HybridCycleController
from .cycle import Cycle
from .disturbance import CallableDisturbance, Disturbance, PeriodicTorque
from .errors import (
    BasisError,
    ConfigError,
    ConstraintError,
    CyclicArmError,
    GainError,
    RobotModelError,
    RobotNotFound,
    SimulationError,
)
from .inner import HighGainLoop, HybridHighGainLoop, InnerLoop, PDLoop
from .laws import LAWS, LiftedLQRLaw, PaperUpdateLaw, UpdateLaw
from .results import Results, Trajectory
from .robot import Robot, available_robots, load_robot
from .sensors import Differentiator, Encoder
from .sim.free import simulate
from .sim.hybrid import simulate_hybrid
from .slow import (
    Basis,
    CallableBasis,
    LegendreBasis,
    MinEnergyBasis,
    Poly3Basis,
    SlowModel,
    lift,
    pd_loop_model,
    triple_integrator,
)

__version__ = "0.1.0"


def __getattr__(name: str):
    # the viewers pull in meshcat: import them on first use (``cyclic_arm.viz.show``)
    if name == "viz":
        import importlib

        return importlib.import_module(".viz", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "LAWS",
    "Basis",
    "BasisError",
    "CallableBasis",
    "CallableDisturbance",
    "ConfigError",
    "ConstraintError",
    "Cycle",
    "CyclicArmError",
    "CyclicController",
    "Differentiator",
    "Disturbance",
    "Encoder",
    "GainError",
    "HighGainLoop",
    "HybridCycleController",
    "HybridHighGainLoop",
    "InnerLoop",
    "LegendreBasis",
    "LiftedLQRLaw",
    "MinEnergyBasis",
    "PDLoop",
    "PaperUpdateLaw",
    "PeriodicTorque",
    "Poly3Basis",
    "Results",
    "Robot",
    "RobotModelError",
    "RobotNotFound",
    "SimulationError",
    "SlowModel",
    "Trajectory",
    "UpdateLaw",
    "__version__",
    "available_robots",
    "lift",
    "load_robot",
    "pd_loop_model",
    "simulate",
    "simulate_hybrid",
    "triple_integrator",
]
