r"""Encoder-based measurement of the slow state z = [q; q̇; q̈] for any inner loop.

:class:`~cyclic_arm.inner.HighGainLoop` measures the exact (q, q̇, q̈). Section 4's robot
only has encoders (resolution π/10000 rad). :class:`EncoderMeasurement` wraps an inner
loop and replaces its measurement: the encoder is read at every simulation step, and at
an interval end z is estimated from the last ``window`` seconds of readings by a
least-squares polynomial fit of degree ``degree`` (a one-sided Savitzky–Golay filter):

    q̂(t_end + τ) ≈ c_0 + c_1 τ + c_2 τ² + …,   z = [c_0; c_1; 2 c_2],   τ ≤ 0.

For N samples of white noise of standard deviation σ the estimates have standard
deviations of order σ/√N, σ√N/(N T_w) and σ√N/(N T_w²) for q, q̇, q̈ (T_w the window
length, times a factor set by the degree); the fit has a bias of order q^{(degree+1)}
T_w^{degree+1−i} for the i-th derivative. Quantisation error is bounded (±resolution/2 per
reading), and the update law's integrators settle where the *estimated* errors vanish on
average, so the true error stays at the level of the estimation error unless the law
amplifies it: law (5) and the lifted LQR feed the estimated q̈ back through P_k⁻¹ (see
docs/generated/laws.md for the measured levels).

Inner loop only: the wrapped loop keeps its damping, feed-forward and integrators. To get
a reading at every step the wrapper declares a sampled loop with zero position gain
(``position_gain = 0``, ``sample_steps = 1``), so the simulator calls :meth:`sample`
each step and adds no feedback. Loops that already have a sampled position feedback are
refused (their sensor is their own).
"""

from __future__ import annotations

import numpy as np

from ..checks import count, positive_number
from ..errors import ConfigError
from ..sensors import Encoder
from ..slow.basis import Basis
from .base import InnerLoop

__all__ = ["EncoderMeasurement", "endpoint_fit_matrix"]


def endpoint_fit_matrix(samples: int, sample_time: float, degree: int) -> np.ndarray:
    r"""Rows giving (q, q̇, q̈) at the newest of ``samples`` equally spaced readings.

    The readings are at τ_j = −(samples − 1 − j)·T_s, j = 0…samples−1 (the last at τ = 0).

    Args:
        samples: number of readings N (> degree).
        sample_time: spacing T_s [s].
        degree: polynomial degree (2 or more, for q̈).

    Returns:
        Array (3, N): z_block = rows @ readings (readings stacked along axis 0).
    """
    tau = -sample_time * np.arange(samples - 1, -1, -1, dtype=float)
    vander = np.vander(tau, degree + 1, increasing=True)  # columns 1, τ, τ², ...
    coef = np.linalg.pinv(vander)  # (degree+1, N): c = coef @ readings
    return np.vstack([coef[0], coef[1], 2.0 * coef[2]])


class EncoderMeasurement(InnerLoop):
    """Wrap ``inner`` so that z is estimated from quantised encoder readings.

    Args:
        inner: the inner loop to wrap (without a sampled position loop).
        encoder: the encoder model (e.g. ``Encoder(resolution=np.pi / 10000)``).
        dt: simulation step [s] (the encoder is read at every step).
        window: length of the fit window [s] (≥ (degree + 1)·dt).
        degree: degree of the fitted polynomial (≥ 2).

    Attributes:
        eps: ε of the wrapped loop, when it has one.
    """

    def __init__(self, inner: InnerLoop, encoder: Encoder, *, dt: float, window: float = 0.05, degree: int = 3) -> None:
        if inner.position_gain is not None:
            raise ConfigError(
                f"{type(inner).__name__} already samples its own sensor; wrap a loop without position feedback",
                field="sensors",
            )
        positive_number(dt, "simulation.dt", unit="s")
        count(degree, "sensors.degree", minimum=2, note="q̈ needs a quadratic term")
        samples = round(window / dt) + 1
        if not np.isfinite(window) or samples < degree + 2:
            raise ConfigError(
                f"window {window} s holds {samples} readings at dt = {dt:g} s; need at least {int(degree) + 2}",
                field="sensors.window",
            )
        self.inner = inner
        self.encoder = encoder
        self.n = int(np.size(inner.damping))
        self.damping = inner.damping
        self.position_gain = np.zeros(self.n)
        self.sample_steps = 1
        self.samples = samples
        self.rows = endpoint_fit_matrix(samples, float(dt), int(degree))
        self._hist = samples - 1  # step readings kept; the end reading completes the window
        self._buf = np.zeros((self._hist, self.n))
        self._count = 0
        self._pending: np.ndarray | None = None
        if hasattr(inner, "eps"):
            self.eps = inner.eps

    def reset(self, q0: np.ndarray, v0: np.ndarray, f_hold: np.ndarray) -> None:
        """Reset the wrapped loop, the encoder and the reading history."""
        self.inner.reset(q0, v0, f_hold)
        self.encoder.reset()
        self._count = 0
        self._pending = None

    def feedforward(self, basis: Basis, delta: float, w: np.ndarray, t: np.ndarray) -> np.ndarray:
        """The wrapped loop's feed-forward."""
        return self.inner.feedforward(basis, delta, w, t)

    def sample(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Read the encoder at the start of a step (the zero position gain ignores it).

        At an interval start the reading taken by :meth:`measure` at the same instant
        is reused, so each instant is read once.
        """
        if self._pending is not None:
            reading, self._pending = self._pending, None
        else:
            reading = self.encoder.read(q)
        self._buf[self._count % self._hist] = reading
        self._count += 1
        return reading

    def measure(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Slow state from the encoder: the fit over the previous readings and one at the interval end.

        Before a full window exists (at t = 0) the robot is at rest by construction, so
        z = [q̂; 0; 0] with q̂ the reading.
        """
        reading = self.encoder.read(q)
        self._pending = reading
        if self._count < self._hist:
            return np.concatenate([reading, np.zeros(2 * self.n)])
        start = self._count % self._hist
        hist = np.vstack([np.roll(self._buf, -start, axis=0), reading[None]])  # oldest first, newest last
        return (self.rows @ hist).ravel()
