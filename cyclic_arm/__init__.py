"""cyclic_arm: cyclic control of robot arms (Lucibello & Panzieri) on Pinocchio.

Layers, each importing only those below it (data flows down):

    cli                      scenario files, argparse, progress, exit codes (design_cli: check, sweep, …)
    experiments              Section 4's two-link experiment (cyclic-arm paper)
    viz, plot_run, plots     meshcat scenes (live on 127.0.0.1, standalone HTML), matplotlib figures
    analysis, sweep          slow plan and feasibility, bases, region of convergence; sweeps on Executors
    guard, design            LimitGuard (plans vs limits, line search on the update); ε-corrected maps
    scenario                 TOML -> validated settings -> robot, controller, run
      hybrid_scenario        the [constraint] table and the hybrid run (Section 3)
    simulate                 semi-implicit closed loop on Pinocchio; returns Results
      simulate_hybrid        constrained plant, force loop of law (10) solved per step
      integrator(_native),   the step loops in Python (the references) and compiled; which one
      hybrid_step(s/_shared/_native)  runs: simulate(step=...), simulate_hybrid(step=...)
    controller               CyclicController: slow model + basis + update law
      hybrid_controller      HybridCycleController: (ζ, χ) cycles on the stacked slow model
      laws                   law (5) and lifted-form laws (UpdateLaw contract)
      slow                   SlowModel (A, V, L_k, P_k), bases λ_k (poly3, min-energy, legendre, …),
                             lifted (Γ, Φ, Ω), (ρ, χ) model
      inner                  InnerLoop contract; Section 2's high-gain loop, Section 4's PD loops, law (10)
    robot, constraint        Pinocchio wrapper; surfaces v(q), charts s(ζ), M, N, R, G
    native                   C++ step kernels (steps.cpp) built on first use against the installed pin
    disturbance              d(q̇, q, t)
    sensors                  encoders (quantisation, noise, dropouts), velocity estimation
    results, io, errors      plain data, atomic writes, CyclicArmError hierarchy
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
from .laws import LAWS, LiftedLQRLaw, PaperLaw, UpdateLaw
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
    "pd_loop_model",
    "simulate",
    "simulate_hybrid",
    "triple_integrator",
]
