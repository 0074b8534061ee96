"""Simulation: one run for every plant, the cycle core, the servos and the plant and step registries."""

from .core import DivergenceRule
from .options import RunOptions
from .plants import PLANTS, Engine, MuJoCoPlant, PinocchioPlant, PlaneContact, Plant, make_plant, run_ticks
from .servo import Servo, Watchdog
from .servo_hybrid import HybridServo
from .simulate import simulate

__all__ = [
           "PLANTS",
           "DivergenceRule",
           "Engine",
           "HybridServo",
           "MuJoCoPlant",
           "PinocchioPlant",
           "PlaneContact",
           "Plant",
           "RunOptions",
           "Servo",
           "Watchdog",
           "make_plant",
           "run_ticks",
           "simulate",
]
