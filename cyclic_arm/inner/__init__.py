"""Inner loops that make the robot behave like the slow model."""

from .base import InnerLoop
from .highgain import HighGainLoop
from .hybrid import HybridHighGainLoop
from .measured import EncoderMeasurement
from .pd import PDLoop

#: The inner loops of the :class:`InnerLoop` contract (law (10), HybridHighGainLoop, has its
#: own: it also closes the force loop).
INNER_LOOPS: tuple[type[InnerLoop], ...] = (HighGainLoop, PDLoop, EncoderMeasurement)

__all__ = ["INNER_LOOPS", "EncoderMeasurement", "HighGainLoop", "HybridHighGainLoop", "InnerLoop", "PDLoop"]
