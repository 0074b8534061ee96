"""Sensor models: encoders (quantisation, noise, dropped samples) and velocity estimation.

Section 4's robot has encoders of resolution π/10000 rad and estimates joint velocity
"by a high gain differentiation of the encoder signals". These components are used by
inner loops when they sample the robot; they hold their own state between samples.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .checks import nonnegative_number, positive_number
from .errors import ConfigError

__all__ = ["Differentiator", "Encoder"]


@dataclass
class Encoder:
    """A joint encoder: q̂ = resolution·round(q/resolution) + noise, or the last reading if dropped.

    Args:
        resolution: quantisation step [rad]; 0 for an ideal encoder.
        noise_std: standard deviation of additive Gaussian noise [rad].
        dropout: probability that a sample is lost (the previous reading is held).
        seed: seed of the noise and dropout generator.
    """

    resolution: float = 0.0
    noise_std: float = 0.0
    dropout: float = 0.0
    seed: int = 0
    _rng: np.random.Generator = field(init=False, repr=False)
    _last: np.ndarray | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        for name in ("resolution", "noise_std"):
            nonnegative_number(getattr(self, name), f"sensors.{name}", unit="rad")
        if not (0.0 <= self.dropout < 1.0):
            raise ConfigError(f"must be in [0, 1), got {self.dropout}", field="sensors.dropout")
        self._rng = np.random.default_rng(self.seed)

    @property
    def ideal(self) -> bool:
        """True when the encoder returns the exact position."""
        return self.resolution == 0 and self.noise_std == 0 and self.dropout == 0

    def reset(self) -> None:
        """Forget the held reading and restart the random stream."""
        self._rng = np.random.default_rng(self.seed)
        self._last = None

    def read(self, q: np.ndarray) -> np.ndarray:
        """One sample of the encoder at true position q [rad]."""
        if self.ideal:
            return np.array(q, float)
        if self._last is not None and self.dropout > 0 and self._rng.random() < self.dropout:
            return self._last.copy()
        out = np.array(q, float)
        if self.resolution > 0:
            out = self.resolution * np.round(out / self.resolution)
        if self.noise_std > 0:
            out = out + self._rng.normal(0.0, self.noise_std, size=out.shape)
        self._last = out
        return out.copy()


class Differentiator:
    r"""High-gain ("dirty") differentiation of a sampled signal.

    The low-pass x' = ω(q̂ − x) is discretised exactly for a zero-order held input,
    x_{k+1} = a x_k + (1 − a) q̂_k with a = e^{−ωT_s}, and the estimate is the slope of the
    filtered position, v̂_k = (x_{k+1} − x_k)/T_s = (1 − a)/T_s · (q̂_k − x_k). On a ramp of
    slope v it converges to exactly v, with a lag of about 1/ω seconds.

    Args:
        n: number of channels.
        sample_time: T_s [s].
        bandwidth: ω [rad/s]; larger is faster and noisier.
    """

    def __init__(self, n: int, sample_time: float, bandwidth: float) -> None:
        sample_time = positive_number(sample_time, "sensors.sample_time", unit="s")
        self.omega = positive_number(bandwidth, "sensors.bandwidth", unit="rad/s")
        self.n = int(n)
        self.a = float(np.exp(-self.omega * sample_time))
        self.gain = (1.0 - self.a) / sample_time
        self.x = np.zeros(self.n)
        self.v = np.zeros(self.n)

    def reset(self, q0: np.ndarray) -> None:
        """Start at rest at q0 [rad]."""
        self.x = np.array(q0, float)
        self.v = np.zeros(self.n)

    def update(self, q_hat: np.ndarray) -> np.ndarray:
        """Feed one sample q̂ [rad]; returns the velocity estimate [rad/s]."""
        self.v = self.gain * (np.asarray(q_hat, float) - self.x)
        self.x = self.a * self.x + (1.0 - self.a) * np.asarray(q_hat, float)
        return self.v.copy()
