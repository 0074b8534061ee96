r"""Section 4's two-link experiment, end to end, and Section 2's scheme on the same task.

The experiment as the paper ran it, with its typos corrected (K_p in N m/rad, not
N m s/rad; the state z lists θ1 twice and is (θ1, θ̇1, r1, θ2, θ̇2, r2)):

* plant: the coupled two-link arm ``two_link_paper`` (Pinocchio), moving in the
  horizontal plane;
* inner loops: f = −K_d θ̇ + η (analog), η = −K_p(θ̂ − r) at 200 Hz with zero-order hold,
  ṙ = u (:class:`~cyclic_arm.inner.PDLoop`);
* sensors: encoders of resolution π/10000 rad; the velocity in the slow state by
  first-order high-gain differentiation of the encoder samples at ω = 100 rad/s
  (:class:`~cyclic_arm.sensors.Differentiator`);
* controller model: the decoupled diag(J1 + J2, J2) θ̈ = f closed with the same loops
  (:func:`~cyclic_arm.slow.pd_loop_model`), z = (θ, θ̇, r) per joint, z_k^d = (q_k, 0, q_k);
* law (5) with E_k = 0.5·I, basis λ = (t, t², t³) per joint, L_1 = 0 in (5a);
* cycle q1 = (π/4, −π/4), q2 = (π/4, 0), q3 = (0, 0), δ = 1 s each, from rest at q3.

Errors are those of the simulated robot at the interval ends t_k: position θ(t_k) − q_k,
velocity θ̇(t_k), and the motor torque f(t_k) = −K_d θ̇(t_k) − K_p(θ̂(t_k) − r(t_k)) that
the digital loop commands at the sample instant t_k (and holds for T_s). The comparison
runs Section 2's generic scheme (high-gain loop ε = 1e-3, triple integrator, law (5) with
L_1) on the same arm, cycle and start, with exact sensors.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..control.cyclic import CyclicController
from ..cycle import Cycle
from ..errors import ConfigError
from ..inner import PDLoop
from ..io import atomic_write_json
from ..results import Results
from ..robot import load_robot
from ..sensors import Encoder
from ..sim import RunOptions, simulate
from ..sim.run import interval_steps
from ..slow import SlowModel, pd_loop_model

__all__ = [
    "BANDWIDTH",
    "FIGURE_CYCLE",
    "EndErrors",
    "PaperReport",
    "end_errors",
    "format_paper",
    "paper_controller",
    "paper_cycle",
    "paper_inner_loop",
    "paper_slow_model",
    "run_paper",
    "write_paper",
]

#: Link inertias about their own joint axes [kg m²].
J1, J2 = 0.447, 0.303
#: Analog velocity gains K_d [N m s/rad] and digital position gains K_p [N m/rad].
KD, KP = (2.0, 0.8), (20.0, 2.0)
#: Period of the digital loop [s] (200 Hz) and encoder resolution [rad].
SAMPLE_TIME, RESOLUTION = 0.005, np.pi / 10000
#: Bandwidth ω of the velocity differentiator [rad/s] (time constant 10 ms = 2 samples).
BANDWIDTH = 100.0
#: E_k = GAIN·I in law (5).
GAIN = 0.5
#: The cycle shown in the paper's Figures 3 to 5.
FIGURE_CYCLE = 47
#: ε of Section 2's high-gain loop in the comparison.
GENERIC_EPS = 1e-3
#: Thresholds of the reproduction checks: Σ position² [rad²], |velocity| [rad/s], |torque| [N m].
POSITION_TOL, VELOCITY_TOL, TORQUE_TOL = 1e-6, 0.01, 0.05


def paper_cycle() -> Cycle:
    """q1 = (π/4, −π/4), q2 = (π/4, 0), q3 = (0, 0) [rad], δ = 1 s each."""
    return Cycle(points=[[np.pi / 4, -np.pi / 4], [np.pi / 4, 0.0], [0.0, 0.0]], durations=[1.0, 1.0, 1.0])


def paper_slow_model(*, sampled: bool = False) -> SlowModel:
    """The controller's model: diag(J1 + J2, J2) closed by the PD loops (continuous or sampled)."""
    return pd_loop_model([J1 + J2, J2], KD, KP, sample_time=SAMPLE_TIME if sampled else None)


def paper_inner_loop(dt: float, *, ideal: bool = False, bandwidth: float = BANDWIDTH) -> PDLoop:
    """The PD loops; quantised encoders and differentiated velocity unless ``ideal``."""
    if ideal:
        return PDLoop(KD, KP, dt=dt, sample_time=SAMPLE_TIME)
    return PDLoop(KD, KP, dt=dt, sample_time=SAMPLE_TIME, encoder=Encoder(resolution=RESOLUTION), bandwidth=bandwidth)


def paper_controller(*, sampled: bool = False) -> CyclicController:
    """Law (5), E_k = 0.5·I, poly3 basis, L_1 = 0 in (5a), on the decoupled PD model."""
    return CyclicController(
        paper_cycle(), gain=GAIN, basis="poly3", slow_model=paper_slow_model(sampled=sampled),
        law_options={"use_start_state": False},
    )


@dataclass
class EndErrors:
    """The robot's state at the interval ends t_{h,k}, and the per-point sums of squares.

    Attributes:
        q_err: θ(t_k) − q_k [rad], shape (cycles, r, n).
        v: θ̇(t_k) [rad/s], shape (cycles, r, n).
        torque: f(t_k) [N m], shape (cycles, r, n).
    """

    q_err: np.ndarray
    v: np.ndarray
    torque: np.ndarray

    def sq(self) -> dict[str, np.ndarray]:
        """Σ over joints of the squared position, velocity and torque errors: (cycles, r) each."""
        return {
            "position": np.sum(self.q_err**2, axis=-1),
            "velocity": np.sum(self.v**2, axis=-1),
            "torque": np.sum(self.torque**2, axis=-1),
        }


def end_errors(
    res: Results, cycle: Cycle, dt: float, torque: Callable[[np.ndarray], np.ndarray] | None = None
) -> EndErrors:
    """Errors at the interval ends, from a run recorded with a trajectory that includes them.

    Args:
        res: the run (``record=True`` with ``record_every`` dividing every interval's steps).
        cycle: its cycle.
        dt: its step [s].
        torque: f(t_k) from the true velocities (cycles, r, n); default ``res.torques``
            (the torque at the end of each interval's last step).
    """
    shape = (res.cycles, cycle.r, cycle.n)
    if res.cycles == 0:  # e.g. interrupted during the first cycle
        return EndErrors(np.zeros(shape), np.zeros(shape), np.zeros(shape))
    if res.trajectory is None:
        raise ConfigError("the run has no recorded trajectory (record=True)", field="experiment")
    steps = np.cumsum(np.tile(interval_steps(cycle.durations, dt), res.cycles))
    rec = np.rint(res.trajectory.t / dt).astype(np.int64)
    idx = np.searchsorted(rec, steps)
    if np.any(idx >= rec.size) or np.any(rec[np.minimum(idx, rec.size - 1)] != steps):
        raise ConfigError("the recorded trajectory does not contain every interval end", field="experiment")
    q = res.trajectory.q[idx].reshape(shape)
    v = res.trajectory.v[idx].reshape(shape)
    tau = res.torques if torque is None else torque(v)
    return EndErrors(q - cycle.points[None], v, np.asarray(tau, float).reshape(shape))


@dataclass
class SchemeRun:
    """One scheme's run: label, Results and the errors at the interval ends."""

    label: str
    results: Results
    errors: EndErrors

    def summary(self, figure_cycle: int) -> dict[str, Any]:
        """Strict-JSON facts of the run (lists, floats)."""
        sq = self.errors.sq()
        c = figure_cycle - 1
        pos = sq["position"]
        below = np.flatnonzero(np.all(pos < POSITION_TOL, axis=1))
        tr = self.results.trajectory
        return {
            "label": self.label,
            "cycles": self.results.cycles,
            "diverged": self.results.diverged,
            "sq_errors": {k: v.tolist() for k, v in sq.items()},
            "figure_cycle": figure_cycle,
            "at_figure_cycle": {
                "position_sq": pos[c].tolist(),
                "position_drop_orders": np.log10(pos[0] / np.maximum(pos[c], np.finfo(float).tiny)).tolist(),
                "max_abs_velocity": np.abs(self.errors.v[c]).max(axis=-1).tolist(),
                "max_abs_torque": np.abs(self.errors.torque[c]).max(axis=-1).tolist(),
                "max_abs_torque_last_step": np.abs(self.results.torques[c]).max(axis=-1).tolist(),
            },
            "last_10_cycles_max": {k: float(v[-10:].max()) for k, v in sq.items()},
            "first_cycle_position_below_tol": int(below[0]) + 1 if below.size else None,
            "peak_abs_torque": np.abs(tr.tau).max(axis=0).tolist(),
            "peak_abs_velocity": np.abs(tr.v).max(axis=0).tolist(),
            "wall_time_s": self.results.wall_time_s,
        }


@dataclass
class PaperReport:
    """The Section 4 run, and Section 2's generic scheme on the same task (if run)."""

    pd: SchemeRun
    generic: SchemeRun | None
    inner: PDLoop
    sampled_model: bool
    dt: float

    @property
    def ideal(self) -> bool:
        """True when the PD run measured the exact position and the true velocity."""
        return self.inner.ideal

    @property
    def sensors(self) -> str:
        """The PD run's sensors, in words."""
        enc = self.inner.encoder
        if enc is None or enc.ideal:
            pos = "exact position"
        elif enc.resolution > 0:
            pos = f"encoder of π/{np.pi / enc.resolution:.0f} rad"
        else:
            pos = f"encoder with noise {enc.noise_std:g} rad"
        diff = self.inner.differentiator
        vel = "true velocity" if diff is None else f"first-order differentiator at {diff.omega:g} rad/s"
        return f"{pos}, {vel}"

    @property
    def figure_cycle(self) -> int:
        """Cycle 47, or the last completed one when fewer ran."""
        return min(FIGURE_CYCLE, self.pd.results.cycles)

    def checks(self) -> dict[str, bool]:
        """The reproduction checks at the figure cycle, on the PD run."""
        s = self.pd.summary(self.figure_cycle)["at_figure_cycle"]
        return {
            "position_sq_below_1e-6": max(s["position_sq"]) < POSITION_TOL,
            "position_drop_3_orders": min(s["position_drop_orders"]) >= 3.0,
            "velocity_below_0.01": max(s["max_abs_velocity"]) < VELOCITY_TOL,
            "torque_below_0.05": max(s["max_abs_torque"]) < TORQUE_TOL,
        }

    def summary(self) -> dict[str, Any]:
        """summary.json: ``sq_errors`` of the PD run, settings, checks, and the comparison."""
        pd = self.pd.summary(self.figure_cycle)
        out: dict[str, Any] = {
            "experiment": "Lucibello & Panzieri, Section 4: two-link arm, PD loops at 200 Hz",
            "cycles": self.pd.results.cycles,
            "sq_errors": pd.pop("sq_errors"),
            "settings": {
                "ideal_sensors": self.ideal,
                "sensors": self.sensors,
                "sample_time_s": SAMPLE_TIME,
                "Kd": list(KD),
                "Kp": list(KP),
                "model_inertia": [J1 + J2, J2],
                "slow_model": "sampled-data" if self.sampled_model else "continuous-time closure",
                "gain": GAIN,
                "basis": "poly3",
                "L1_in_5a": 0,
                "dt_s": self.dt,
                "torque_at_t_k": "f(t_k) = -Kd v(t_k) - Kp (theta_hat(t_k) - r(t_k)), held for T_s",
            },
            "checks": self.checks(),
            "pd": pd,
        }
        if self.generic is not None:
            out["generic"] = self.generic.summary(self.figure_cycle)
        return _strict(out)


def _strict(x: Any) -> Any:
    """Non-finite floats to None, recursively (strict JSON)."""
    if isinstance(x, dict):
        return {k: _strict(v) for k, v in x.items()}
    if isinstance(x, list):
        return [_strict(v) for v in x]
    if isinstance(x, float):
        return x if np.isfinite(x) else None
    return x


def run_paper(
    cycles: int = 50,
    *,
    ideal: bool = False,
    dt: float = 1e-3,
    bandwidth: float = BANDWIDTH,
    sampled_model: bool = False,
    compare: bool = True,
    inner: PDLoop | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> PaperReport:
    """Run Section 4's experiment (and, with ``compare``, Section 2's scheme on it).

    Args:
        cycles: number of cycles.
        ideal: exact encoder and true velocity instead of quantisation and differentiation.
        dt: simulation step [s]; must divide T_s = 5 ms.
        bandwidth: ω of the velocity differentiator [rad/s].
        sampled_model: use the sampled-data slow model instead of the continuous closure.
        compare: also run the generic high-gain scheme (ε = 1e-3).
        inner: a PD loop to use instead of the one ``ideal`` and ``bandwidth`` describe
            (e.g. another sensor combination); it must sample at T_s with step ``dt``.
        progress: called as ``progress(done, total)`` over both runs' cycles.
    """
    robot = load_robot("two_link_paper")
    ctrl = paper_controller(sampled=sampled_model)
    cycle = ctrl.cycle
    inner = inner if inner is not None else paper_inner_loop(dt, ideal=ideal, bandwidth=bandwidth)
    total = cycles * (2 if compare else 1)

    def prog(offset: int) -> Callable[[int, int], None] | None:
        return None if progress is None else (lambda done, _: progress(offset + done, total))

    common = RunOptions(cycles=cycles, dt=dt, q0=cycle.points[-1], record=True, record_every=1)
    res = simulate(robot, ctrl, common.replace(progress=prog(0)), inner=inner)
    pd_err = end_errors(res, cycle, dt, torque=lambda v: inner.torque(res.states, v))
    pd = SchemeRun("Section 4: PD loops at 200 Hz, decoupled model", res, pd_err)
    generic = None
    if compare and res.cycles and not res.interrupted:
        gctrl = CyclicController(cycle, gain=GAIN, basis="poly3")
        gres = simulate(robot, gctrl, common.replace(eps=GENERIC_EPS, progress=prog(cycles)))
        generic = SchemeRun(f"Section 2: high gain, eps = {GENERIC_EPS:g}", gres, end_errors(gres, cycle, dt))
    return PaperReport(pd, generic, inner, sampled_model, float(dt))


def write_paper(report: PaperReport, out: str | Path) -> list[Path]:
    """Write fig3–fig8.png and summary.json into ``out``; returns the paths."""
    from ..plots import plot_convergence, plot_cycle_signal

    out = Path(out)
    res, c = report.pd.results, report.figure_cycle
    mode = "ideal sensors" if report.ideal else "quantised encoder"  # short, for the titles
    paths = []
    signals = (("fig3", "q", "Link positions"), ("fig4", "v", "Link velocities"), ("fig5", "tau", "Motor torques"))
    for name, sig, what in signals:
        paths.append(plot_cycle_signal(res, c, sig, out / f"{name}.png",
                                       title=f"{what} during cycle {c} ({mode})"))
    sq = report.pd.errors.sq()
    errors = (("fig6", "position", "rad²"), ("fig7", "velocity", "(rad/s)²"), ("fig8", "torque", "(N m)²"))
    for name, key, unit in errors:
        paths.append(plot_convergence(sq[key], out / f"{name}.png", ylabel=f"sum of squared {key} errors [{unit}]",
                                      title=f"{key.capitalize()} errors at the three points ({mode})"))
    paths.append(atomic_write_json(out / "summary.json", report.summary()))
    return paths


def format_paper(report: PaperReport) -> str:
    """The printed report: errors per cycle, the checks, and the comparison table."""
    c = report.figure_cycle
    sq = report.pd.errors.sq()
    lines = [f"Section 4 experiment ({report.sensors})", "sum over joints of squared errors at the points 1 / 2 / 3"]
    head = f"{'cycle':>5}  {'position [rad²]':>32}  {'velocity [(rad/s)²]':>32}  {'torque [(N m)²]':>32}"
    lines += [head, "-" * len(head)]
    n = report.pd.results.cycles
    for h in sorted({1, 2, 5, 10, 20, 30, 40, c, n} & set(range(1, n + 1))):
        cells = ["/".join(f"{x:.1e}" for x in sq[k][h - 1]) for k in ("position", "velocity", "torque")]
        lines.append(f"{h:>5}  " + "  ".join(f"{cell:>32}" for cell in cells))
    s = report.pd.summary(c)["at_figure_cycle"]
    lines.append("")
    lines.append(f"cycle {c} at t = 1, 2, 3 s: max |velocity| "
                 + ", ".join(f"{x:.2e}" for x in s["max_abs_velocity"]) + " rad/s; max |torque| "
                 + ", ".join(f"{x:.2e}" for x in s["max_abs_torque"]) + " N m")
    lines.append("  (torque on the last step before t_k, held from the sample at t_k - 5 ms: "
                 + ", ".join(f"{x:.2e}" for x in s["max_abs_torque_last_step"]) + " N m)")
    for name, ok in report.checks().items():
        lines.append(f"check {name}: {'ok' if ok else 'NOT MET'}")
    lines.append("")
    lines.append(_comparison(report))
    return "\n".join(lines)


def _comparison(report: PaperReport) -> str:
    c = report.figure_cycle
    runs = [report.pd] + ([report.generic] if report.generic is not None else [])
    summ = [r.summary(c) for r in runs]
    rows: list[tuple[str, list[str]]] = [
        ("inner loop", ["f = -Kd v - Kp(th - r), Kd = (2, 0.8), Kp = (20, 2)",
                        f"f = -(v - eta)/eps, 1/eps = {1 / GENERIC_EPS:g}"]),
        ("slow model", ["decoupled diag(J1+J2, J2) + loops, L1 = 0", "triple integrator, law (5) with L1"]),
        ("sensors", [report.sensors, "exact q, v, a"]),
        ("cycle 1 max sum pos² [rad²]", [f"{max(s['sq_errors']['position'][0]):.2e}" for s in summ]),
        (f"cycle {c} max sum pos² [rad²]", [f"{max(s['at_figure_cycle']['position_sq']):.2e}" for s in summ]),
        ("last 10 cycles max sum pos²", [f"{s['last_10_cycles_max']['position']:.2e}" for s in summ]),
        ("first cycle with all sum pos² < 1e-6",
         [str(s["first_cycle_position_below_tol"]) if s["first_cycle_position_below_tol"] else "-" for s in summ]),
        (f"cycle {c} max |v(t_k)| [rad/s]", [f"{max(s['at_figure_cycle']['max_abs_velocity']):.2e}" for s in summ]),
        (f"cycle {c} max |f(t_k)| [N m]", [f"{max(s['at_figure_cycle']['max_abs_torque']):.2e}" for s in summ]),
        ("peak |f| over the run [N m]", ["/".join(f"{x:.2f}" for x in s["peak_abs_torque"]) for s in summ]),
        ("peak |v| over the run [rad/s]", ["/".join(f"{x:.2f}" for x in s["peak_abs_velocity"]) for s in summ]),
        ("wall time [s]", [f"{s['wall_time_s']:.2f}" for s in summ]),
    ]
    rows = [(k, v[: len(runs)]) for k, v in rows]
    w0 = max(len(k) for k, _ in rows)
    widths = [max(len(r.label), *(len(v[i]) for _, v in rows)) for i, r in enumerate(runs)]
    out = [f"{'':<{w0}}  " + "  ".join(f"{r.label:<{w}}" for r, w in zip(runs, widths, strict=True))]
    out.append("-" * len(out[0]))
    out += [f"{k:<{w0}}  " + "  ".join(f"{x:<{w}}" for x, w in zip(v, widths, strict=True)) for k, v in rows]
    return "\n".join(line.rstrip() for line in out)
