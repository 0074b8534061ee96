"""Update laws: law (5) of the paper and laws designed on the lifted form.

``LAWS`` maps a scenario's ``[controller] law`` name to its class.
"""

from .base import Design, UpdateLaw, slow_cycle_matrix, slow_radius
from .corrected import EpsilonCorrectedLaw
from .internal import InternalStateLaw
from .lqr import LiftedLQRLaw
from .paper import PaperUpdateLaw, gain_matrices

#: Registered laws: name -> class (each has a one-line ``description``).
LAWS: dict[str, type[UpdateLaw]] = {
    cls.name: cls for cls in (PaperUpdateLaw, LiftedLQRLaw, InternalStateLaw, EpsilonCorrectedLaw)
}

__all__ = [
    "LAWS",
    "Design",
    "EpsilonCorrectedLaw",
    "InternalStateLaw",
    "LiftedLQRLaw",
    "PaperUpdateLaw",
    "UpdateLaw",
    "gain_matrices",
    "slow_cycle_matrix",
    "slow_radius",
]
