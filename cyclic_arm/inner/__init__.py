"""Inner loops that make the robot behave like the slow model."""

from .base import InnerLoop
from .highgain import HighGainLoop
from .pd import PDLoop

__all__ = ["HighGainLoop", "InnerLoop", "PDLoop"]
