"""Model-based design: quantities computed from the robot and handed to a law as matrices."""

from .epsilon import corrected_maps, first_order_end_state

__all__ = ["corrected_maps", "first_order_end_state"]
