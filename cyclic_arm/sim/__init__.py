"""Simulation: one run loop for the free and the constrained arm, and the step registry."""

from .free import simulate
from .hybrid import simulate_hybrid

__all__ = ["simulate", "simulate_hybrid"]
