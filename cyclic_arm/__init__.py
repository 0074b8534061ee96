"""cyclic_arm: cyclic control of robot arms (Lucibello & Panzieri) on Pinocchio.

The public API. Each subpackage is one room of a layer, and each room imports only the
rooms below it; the layer sketch is in docs/architecture.md, and
``tests/contracts/test_layers.py`` holds the code to it.
"""

from .constraint import (
    Constraint,
    CoulombFriction,
    FrameConstraint,
    FrameLine,
    FramePlane,
    FrameSphere,
    TangentialReaction,
    ViscousFriction,
    make_constraint,
    project,
)
from .control import LimitGuard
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
    UnitsWarning,
)
from .inner import HighGainLoop, HybridHighGainLoop, InnerLoop, PDLoop
from .laws import LAWS, LiftedLQRLaw, PaperUpdateLaw, UpdateLaw
from .results import Results, Trajectory
from .robot import Payload, Robot, available_robots, load_robot, with_payload
from .sensors import Differentiator, Encoder
from .sim import (
    PLANTS,
    DivergenceRule,
    Engine,
    HybridServo,
    MuJoCoPlant,
    PinocchioPlant,
    PlaneContact,
    Plant,
    RunOptions,
    Servo,
    Watchdog,
    make_plant,
    run_ticks,
    simulate,
)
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
    "PLANTS",
    "Basis",
    "BasisError",
    "CallableBasis",
    "CallableDisturbance",
    "ConfigError",
    "Constraint",
    "ConstraintError",
    "CoulombFriction",
    "Cycle",
    "CyclicArmError",
    "CyclicController",
    "Differentiator",
    "Disturbance",
    "DivergenceRule",
    "Encoder",
    "Engine",
    "FrameConstraint",
    "FrameLine",
    "FramePlane",
    "FrameSphere",
    "GainError",
    "HighGainLoop",
    "HybridCycleController",
    "HybridHighGainLoop",
    "HybridServo",
    "InnerLoop",
    "LegendreBasis",
    "LiftedLQRLaw",
    "LimitGuard",
    "MinEnergyBasis",
    "MuJoCoPlant",
    "PDLoop",
    "PaperUpdateLaw",
    "Payload",
    "PeriodicTorque",
    "PinocchioPlant",
    "PlaneContact",
    "Plant",
    "Poly3Basis",
    "Results",
    "Robot",
    "RobotModelError",
    "RobotNotFound",
    "RunOptions",
    "Servo",
    "SimulationError",
    "SlowModel",
    "TangentialReaction",
    "Trajectory",
    "UnitsWarning",
    "UpdateLaw",
    "ViscousFriction",
    "Watchdog",
    "__version__",
    "available_robots",
    "lift",
    "load_robot",
    "make_constraint",
    "make_plant",
    "pd_loop_model",
    "project",
    "run_ticks",
    "simulate",
    "triple_integrator",
    "with_payload",
]
