r"""Section 4's inner loops: analog velocity feedback and a digital proportional loop.

    f(t) = −K_d θ̇(t) + η(t),    η(t) = −K_p (θ̂(t_s) − r(t_s)),  t ∈ [t_s, t_s + T_s),
    ṙ = u  (one integrator per joint).

The velocity loop is analog (tachometer, continuous): it is the inner-loop damping
D = K_d that the simulator treats implicitly. The proportional loop is digital: every
T_s (200 Hz in the paper) the encoder is read and η is held (zero-order hold) until the
next sample. The held term splits into the sampled feedback −K_p θ̂(t_s), which the
simulator takes from :meth:`PDLoop.sample`, and the feed-forward K_p r(t_s), which
:meth:`PDLoop.feedforward` returns, r also being held at the sample instants.

The slow state measured at an interval end is z = [θ̂; θ̂̇; r] in blocks of n: the encoder
reading, the velocity estimated by high-gain differentiation of the encoder samples
(:class:`~cyclic_arm.sensors.Differentiator`), and the integrator output. An ideal loop
(no ``encoder``, no ``bandwidth``) uses the exact position and the true velocity.
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from ..sensors import Differentiator, Encoder
from ..slow.basis import Basis, iterated_integrals
from .base import InnerLoop

__all__ = ["PDLoop"]


def _gains(val: np.ndarray, n: int, field: str) -> np.ndarray:
    arr = np.atleast_1d(np.asarray(val, float))
    if arr.shape != (n,) or not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise ConfigError(f"must be {n} finite values > 0, got {np.asarray(val).tolist()}", field=field)
    return arr


class PDLoop(InnerLoop):
    r"""f = −K_d θ̇ + η, η = −K_p(θ̂_s − r_s) sampled every T_s with zero-order hold, ṙ = u.

    Args:
        kd: K_d, analog velocity gain per joint [N m s/rad].
        kp: K_p, digital position gain per joint [N m/rad].
        dt: simulation step [s]; it must divide ``sample_time``.
        sample_time: T_s, period of the digital loop [s] (paper: 1/200 s).
        encoder: position sensor read at each sample; ``None`` reads the exact position.
        bandwidth: ω of the velocity differentiator [rad/s]; ``None`` measures the true
            velocity (an ideal tachometer at the interval ends).

    Raises:
        ConfigError: non-positive gains, or dt not dividing T_s.
    """

    def __init__(
        self,
        kd: np.ndarray,
        kp: np.ndarray,
        *,
        dt: float,
        sample_time: float = 0.005,
        encoder: Encoder | None = None,
        bandwidth: float | None = None,
    ) -> None:
        n = int(np.size(kd))
        self.n = n
        self.damping = _gains(kd, n, "inner.kd")
        self.position_gain = _gains(kp, n, "inner.kp")
        if not (np.isfinite(dt) and dt > 0 and np.isfinite(sample_time) and sample_time >= dt):
            raise ConfigError(f"need 0 < dt <= sample_time, got dt = {dt}, sample_time = {sample_time}",
                              field="inner.sample_time")
        steps = round(sample_time / dt)
        if abs(steps * dt - sample_time) > 1e-9 * sample_time:
            raise ConfigError(f"dt = {dt:g} s must divide the sample time {sample_time:g} s", field="simulation.dt")
        self.dt = float(dt)
        self.sample_time = float(sample_time)
        self.sample_steps = steps
        self.encoder = encoder
        self.differentiator = None if bandwidth is None else Differentiator(n, self.sample_time, bandwidth)
        self.r = np.zeros(n)
        self._step = 0  # simulation step at the end of the last planned interval
        self._read_step = -1  # step of the cached sample
        self._q_hat = np.zeros(n)
        self._v_hat = np.zeros(n)
        self._cache: dict[tuple[int, float, int], tuple[np.ndarray, np.ndarray]] = {}

    @property
    def ideal(self) -> bool:
        """True when position and velocity are measured exactly."""
        return (self.encoder is None or self.encoder.ideal) and self.differentiator is None

    # ------------------------------------------------------------------ sensors
    def _read(self, step: int, q: np.ndarray) -> None:
        """Take the sample of simulation step ``step`` once (encoder, then differentiator)."""
        if step == self._read_step:
            return
        self._q_hat = np.array(q, float) if self.encoder is None else self.encoder.read(q)
        if self.differentiator is not None:
            self._v_hat = self.differentiator.update(self._q_hat)
        self._read_step = step

    def sample(self, t: float, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Encoder reading θ̂(t_s) [rad] at the sample instant t [s] (taken once per instant)."""
        self._read(round(t / self.dt), q)
        return self._q_hat

    # ------------------------------------------------------------------ contract
    def reset(self, q0: np.ndarray, v0: np.ndarray, f_hold: np.ndarray) -> None:
        """Sample at t = 0 and set r(0) so that −K_p(θ̂ − r) − K_d q̇ = f_hold."""
        if self.encoder is not None:
            self.encoder.reset()
        self._step, self._read_step = 0, -1
        self._read(0, q0)
        if self.differentiator is not None:
            self.differentiator.reset(self._q_hat)
            self._v_hat = np.zeros(self.n)
        f_hold = np.asarray(f_hold, float)
        self.r = self._q_hat + (f_hold + self.damping * np.asarray(v0, float)) / self.position_gain

    def _integrals(self, basis: Basis, delta: float, samples: int) -> tuple[np.ndarray, np.ndarray]:
        key = (id(basis), float(delta), samples)
        if key not in self._cache:
            instants = self.sample_time * np.arange(samples)
            self._cache[key] = (
                iterated_integrals(basis, delta, instants, 0),
                iterated_integrals(basis, delta, np.array([float(delta)]), 0)[0],
            )
        return self._cache[key]

    def feedforward(self, basis: Basis, delta: float, w: np.ndarray, t: np.ndarray) -> np.ndarray:
        """K_p r(t_s), r held at the sample instants t_s of the interval; advances r to δ.

        Raises:
            ConfigError: when the interval is not a whole number of sample periods.
        """
        ns = len(t)
        if ns % self.sample_steps:
            raise ConfigError(
                f"the interval δ = {delta:g} s must be a whole number of sample periods T_s = {self.sample_time:g} s",
                field="cycle.durations",
            )
        i0_s, i0_end = self._integrals(basis, delta, ns // self.sample_steps)
        r_s = self.r + i0_s @ w
        self.r = self.r + i0_end @ w
        self._step += ns
        return np.repeat(self.position_gain * r_s, self.sample_steps, axis=0)

    def measure(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """The slow state z = [θ̂; θ̂̇; r] at the interval end (a sample instant), in blocks of n."""
        self._read(self._step, q)
        vel = np.array(v, float) if self.differentiator is None else self._v_hat
        return np.concatenate([self._q_hat, vel, self.r])

    def torque(self, z: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Motor torque f = −K_d q̇ − K_p(θ̂ − r) [N m] on the sample period that starts at z's instant.

        Args:
            z: measured slow states [θ̂; θ̂̇; r], shape (..., 3n) (the velocity block is not used).
            v: the true (tachometer) velocities at those instants [rad/s], shape (..., n).
        """
        n, z = self.n, np.asarray(z, float)
        return -self.damping * np.asarray(v, float) - self.position_gain * (z[..., :n] - z[..., 2 * n :])
