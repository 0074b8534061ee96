"""Control: the cycle controllers, the limit guard and the ε-corrected maps (slow level only)."""

from .cyclic import CyclicController
from .epsilon import corrected_maps, first_order_end_state
from .guard import GuardEvent, LimitGuard
from .hybrid import HybridCycleController

__all__ = ["CyclicController", "GuardEvent", "HybridCycleController", "LimitGuard", "corrected_maps",
           "first_order_end_state"]
