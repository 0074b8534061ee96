"""cyclic_arm: cyclic control of robot arms (Lucibello & Panzieri) on Pinocchio.

Layers, each importing only those below it (data flows down):

    cli                      scenario files, argparse, progress, exit codes
    analysis, sweep          slow plan and feasibility, bases, region of convergence; sweeps on Executors
    scenario                 TOML -> validated settings -> robot, controller, run
    simulate                 semi-implicit closed loop on Pinocchio; returns Results
    controller               CyclicController: slow model + basis + update law
      laws                   law (5) and lifted-form laws (UpdateLaw contract)
      slow                   SlowModel (A, V, L_k, P_k), bases λ_k (poly3, min-energy, legendre), lifted (Γ, Φ, Ω)
      inner                  InnerLoop contract; Section 2's high-gain loop
    robot, disturbance       Pinocchio wrapper (B, c, g, ABA, RNEA, limits), d(q̇, q, t)
    sensors                  encoders (quantisation, noise, dropouts), velocity estimation
    results, io, errors      plain data, atomic writes, CyclicArmError hierarchy
"""

from .controller import CyclicController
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
from .inner import HighGainLoop, InnerLoop
from .laws import LAWS, LiftedLQRLaw, PaperLaw, UpdateLaw
from .results import Results, Trajectory
from .robot import Robot, available_robots, load_robot
from .sensors import Differentiator, Encoder
from .simulate import simulate
from .slow import (
    Basis,
    CallableBasis,
    LegendreBasis,
    MinEnergyBasis,
    Poly3Basis,
    SlowModel,
    lift,
    triple_integrator,
)

__version__ = "0.1.0"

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
    "InnerLoop",
    "LegendreBasis",
    "LiftedLQRLaw",
    "MinEnergyBasis",
    "PaperLaw",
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
    "simulate",
    "triple_integrator",
]
