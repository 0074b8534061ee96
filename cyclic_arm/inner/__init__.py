"""Inner loops that make the robot behave like the slow model."""

from .base import InnerLoop
from .highgain import HighGainLoop
from .hybrid import HybridHighGainLoop

__all__ = ["HighGainLoop", "HybridHighGainLoop", "InnerLoop"]
