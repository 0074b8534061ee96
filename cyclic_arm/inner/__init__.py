"""Inner loops that make the robot behave like the slow model."""

from .base import InnerLoop
from .highgain import HighGainLoop
from .hybrid import HybridHighGainLoop
from .measured import EncoderMeasurement
from .pd import PDLoop

__all__ = ["EncoderMeasurement", "HighGainLoop", "HybridHighGainLoop", "InnerLoop", "PDLoop"]
