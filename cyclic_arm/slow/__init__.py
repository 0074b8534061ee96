"""Slow level: slow models (A, V, L_k, P_k), control bases λ_k and the lifted form."""

from .basis import (
    BASES,
    Basis,
    BlockBasis,
    BumpBasis,
    CallableBasis,
    LegendreBasis,
    MinEnergyBasis,
    Poly3Basis,
    iterated_integrals,
    make_basis,
)
from .hybrid import HYBRID_BLOCKS, hybrid_basis, hybrid_model
from .lifted import LiftedSystem, lift
from .model import COND_LIMIT, SlowModel, triple_integrator
from .pd import SampledPDModel, pd_loop_model

__all__ = [
    "BASES",
    "COND_LIMIT",
    "HYBRID_BLOCKS",
    "Basis",
    "BlockBasis",
    "BumpBasis",
    "CallableBasis",
    "LegendreBasis",
    "LiftedSystem",
    "MinEnergyBasis",
    "Poly3Basis",
    "SampledPDModel",
    "SlowModel",
    "hybrid_basis",
    "hybrid_model",
    "iterated_integrals",
    "lift",
    "make_basis",
    "pd_loop_model",
    "triple_integrator",
]
