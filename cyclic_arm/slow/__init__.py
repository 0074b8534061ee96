"""Slow level: slow models (A, V, L_k, P_k), control bases λ_k and the lifted form."""

from .basis import (
    BASES,
    Basis,
    CallableBasis,
    LegendreBasis,
    MinEnergyBasis,
    Poly3Basis,
    iterated_integrals,
    make_basis,
)
from .lifted import LiftedSystem, lift
from .model import COND_LIMIT, SlowModel, triple_integrator

__all__ = [
    "BASES",
    "COND_LIMIT",
    "Basis",
    "CallableBasis",
    "LegendreBasis",
    "LiftedSystem",
    "MinEnergyBasis",
    "Poly3Basis",
    "SlowModel",
    "iterated_integrals",
    "lift",
    "make_basis",
    "triple_integrator",
]
