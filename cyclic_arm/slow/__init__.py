"""Slow level: slow models (A, V, L_k, P_k), control bases λ_k and the lifted form."""

from .basis import Basis, CallableBasis, Poly3Basis, iterated_integrals, make_basis
from .lifted import LiftedSystem, lift
from .model import COND_LIMIT, SlowModel, triple_integrator
from .pd import SampledPDModel, pd_loop_model

__all__ = [
    "COND_LIMIT",
    "Basis",
    "CallableBasis",
    "LiftedSystem",
    "Poly3Basis",
    "SampledPDModel",
    "SlowModel",
    "iterated_integrals",
    "lift",
    "make_basis",
    "pd_loop_model",
    "triple_integrator",
]
