"""Hybrid cycles on a real contact: law (10) on MuJoCo's soft, unilateral, frictional contact.

The bundled wall scenario (``examples/scenarios/wall_two_link.toml``: the two-link arm's tip on
the wall x = 0.6 m, three heights, 5/10/5 N, a T-periodic disturbance) runs through the servo
API on MuJoCo with a plane and a sphere on the tip
(:class:`cyclic_arm.sim.plants.contact.PlaneContact`), the force read after each step and fed
back one tick later. Three tables:

1. the compliant tick form of law (10) (the default) for contact time constants (``solref``)
   0.005, 0.02 (MuJoCo's default) and 0.1 s, friction 0 and 0.5, ε = 1e-3 and 1e-2, a low
   impedance, and friction 0.5 and 1 (MuJoCo's default) on an elliptic cone with a weakly damped
   friction reference, next to our ideal bilateral plant on the same cycle;
2. at MuJoCo's default contact: its force gain k = 0, 0.5, 0.9, and 1.2 beyond the bound k < 1
   (a :class:`~cyclic_arm.inner.force_laws.CompliantForceLaw` built directly, past the configuration's
   check), and its tangential damping taken explicitly (``dt = 0`` in the law);
3. the paper's law (10) as written, with the force readings of its first ticks.

Writes ``docs/generated/mujoco_contact.md``.

    python benchmarks/mujoco_contact.py [--cycles 40]
"""

from __future__ import annotations

import argparse
import itertools
import time
from pathlib import Path
from unittest import mock

import numpy as np

from cyclic_arm import MuJoCoPlant, PinocchioPlant, PlaneContact, RunOptions, simulate
from cyclic_arm.inner.force_laws import CompliantForceLaw
from cyclic_arm.scenario import load_scenario
from cyclic_arm.scenario.build import build
from cyclic_arm.sim.plants.contact import DEFAULT_SOLIMP
from cyclic_arm.sim.plants.mujoco import MuJoCoEngine

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "examples" / "scenarios" / "wall_two_link.toml"
OUT = ROOT / "docs" / "generated" / "mujoco_contact.md"
TIMECONSTS = (0.005, 0.02, 0.1)
FRICTIONS = (0.0, 0.5)
EPSILONS = (1e-3, 1e-2)
LOW_IMPEDANCE = (1e-4, 1e-4, 0.001, 0.5, 2.0)
#: An elliptic cone with a weakly damped friction reference: the sliding tip stays on the wall.
ELLIPTIC = {"cone": "elliptic", "solreffriction": (-1e-9, -0.01)}
TAN_TARGET, FORCE_TARGET = 1e-4, 0.05  # rad, N


def _setup():
    b = build(load_scenario(SCENARIO))
    kw = {"constraint": b.plant.constraint, "dt": b.options.dt, "initial_offset": b.options.initial_offset,
          "disturbance": b.disturbance}
    return b.robot, b.controller, kw


def run(eps: float, cycles: int, *, tc: float = 0.02, friction: float = 0.0, solimp=DEFAULT_SOLIMP,
        force_law: str = "compliant", force_gain: float = 0.0, explicit: bool = False, **contact) -> dict:
    """One MuJoCo run; every force reading is kept (the first one ends the settle phase)."""
    robot, ctrl, kw = _setup()
    true = kw["constraint"]
    plane = PlaneContact("tip", tuple(true.normal), true.offset, solref=(tc, 1.0), solimp=solimp,
                         friction=friction, **contact)
    readings: list[float] = []
    original = MuJoCoEngine.force

    def recorded(self):
        chi = original(self)
        readings.append(float(chi[0]))
        return chi

    if force_law == "compliant" and (force_gain >= 1 or explicit):  # table 2: past the configuration's checks
        force_law = CompliantForceLaw(true, ctrl.chart, eps=eps, dt=0.0 if explicit else kw["dt"],
                                      inertia=robot.mass_matrix, force_gain=force_gain)
    with mock.patch.object(MuJoCoEngine, "force", recorded):
        t0 = time.perf_counter()
        options = RunOptions(cycles=cycles, eps=eps, dt=kw["dt"], initial_offset=kw["initial_offset"])
        plant = MuJoCoPlant(contact=plane, force_law=force_law, force_gain=force_gain)
        res = simulate(robot, ctrl, options, plant=plant, disturbance=kw["disturbance"])
        wall = time.perf_counter() - t0
    chi = np.array(readings[1:])  # one reading per tick after the settle
    ticks = round(float(np.sum(ctrl.durations)) / kw["dt"])
    done = res.errors["tangent"].shape[0]
    last = chi[(done - 1) * ticks: done * ticks] if done else chi[:0]
    return {"res": res, "wall": wall, "first": readings[:8], "off": float(np.mean(chi == 0.0)) if chi.size else 0.0,
            "off_last": float(np.mean(last == 0.0)) if last.size else float("nan")}


def ideal(eps: float, cycles: int) -> dict:
    robot, ctrl, kw = _setup()
    options = RunOptions(cycles=cycles, eps=eps, dt=kw["dt"], initial_offset=kw["initial_offset"])
    plant = PinocchioPlant(constraint=kw["constraint"])
    return {"res": simulate(robot, ctrl, options, plant=plant, disturbance=kw["disturbance"])}


def _errors(res) -> tuple[int, float, float, int | None]:
    """(cycles done, last cycle's tangent and force errors, first cycle meeting the target)."""
    done = res.errors["tangent"].shape[0]
    if not done:
        return 0, float("nan"), float("nan"), None
    tan, force = res.errors["tangent"].max(axis=1), res.errors["force"].max(axis=1)
    met = np.nonzero((tan < TAN_TARGET) & (force < FORCE_TARGET))[0]
    return done, float(tan[-1]), float(force[-1]), int(met[0]) + 1 if met.size else None


def _row(cells: list[str], out: dict) -> str:
    res = out["res"]
    done, tan, force, first = _errors(res)
    met = done > 0 and tan < TAN_TARGET and force < FORCE_TARGET and not res.diverged
    off = f"{100 * out['off']:.1f} / {100 * out['off_last']:.1f}" if "off" in out else ""
    return "| " + " | ".join([*cells, str(done), f"{tan:.3g}", f"{force:.3g}", "" if first is None else str(first),
                              off, "yes" if met else "no", res.stop_reason or ""]) + " |"


HEAD = ("cycles done | tangent error [rad] | force error [N] | first cycle on target | ticks off the wall, all / "
        "last cycle [%] | "
        "target met | stop |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=40)
    args = ap.parse_args()
    n = args.cycles
    compliant = []
    for eps in EPSILONS:
        compliant.append(_row(["ideal bilateral (ours)", "rigid", "0", "–", f"{eps:g}"], ideal(eps, n)))
        for tc in TIMECONSTS:
            for fr in FRICTIONS:
                compliant.append(_row(["MuJoCo", f"{tc:g}", f"{fr:g}", "pyramidal", f"{eps:g}"],
                                      run(eps, n, tc=tc, friction=fr)))
        compliant.append(_row(["MuJoCo, d = 1e-4", "0.02", "0", "pyramidal", f"{eps:g}"],
                              run(eps, n, solimp=LOW_IMPEDANCE)))
        for fr in (0.5, 1.0):
            compliant.append(_row(["MuJoCo", "0.02", f"{fr:g}", "elliptic, solreffriction (−1e-9, −0.01)",
                                   f"{eps:g}"], run(eps, n, friction=fr, **ELLIPTIC)))
    gains = [_row([f"{k:g}", "at the tick's end"], run(1e-3, n, force_gain=k)) for k in (0.0, 0.5, 0.9, 1.2)]
    gains.append(_row(["0", "explicit"], run(1e-3, n, explicit=True)))
    paper = []
    for eps in EPSILONS:
        out = run(eps, n, force_law="paper")
        chi = out["first"]
        growth = [abs(b - chi[0]) / abs(a - chi[0]) for a, b in itertools.pairwise(chi[1:])
                  if abs(a - chi[0]) > 1e-9 and b > 0]
        paper.append(_row([f"{eps:g}", ", ".join(f"{x:.4g}" for x in chi),
                           ", ".join(f"{g:.0f}" for g in growth)], out))
    text = (
        f"# Law (10) on a real contact (MuJoCo)\n\n`python benchmarks/mujoco_contact.py --cycles {n}`: the wall "
        "scenario (5/10/5 N at three tip heights, its T-periodic disturbance, its start 0.05 rad off the last "
        "point), ε as listed, dt = 1e-3 s, the force read after each step and fed back one tick late. Target: "
        "force error < 0.05 N and tangent error < 1e-4 rad "
        "after the cycles. Errors are those of the last completed cycle (max over its points); `first cycle on "
        "target` is the first cycle whose errors meet the target; `ticks off the wall` is the share of the force "
        "readings that are zero, over the run and over its last completed cycle.\n\n"
        "## 1. The compliant tick form of law (10) (`[plant] force_law = \"compliant\"`, the default; k = 0)\n\n"
        "| plant | solref time constant [s] | friction | cone | ε | " + HEAD + "\n"
        "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---|---|\n" + "\n".join(compliant) + "\n\n"
        "## 2. Its force gain k and its tangential damping (ε = 1e-3, MuJoCo's default solref and solimp, no "
        "friction)\n\n"
        "k = 1.2 is refused by the configuration (k must be < 1); it runs here past that check. `explicit`: the "
        "tangential damping (1/ε) S̃ ζ̇ at the tick's start instead of its end.\n\n"
        "| k | tangential damping | " + HEAD + "\n|---:|---|---:|---:|---:|---:|---:|---|---|\n" + "\n".join(gains)
        + "\n\n"
        "## 3. The paper's law (10) as written (`force_law = \"paper\"`), MuJoCo's default contact, no friction\n\n"
        "`χ of the first ticks`: the first reading ends the 1 s settle under the holding torque (χ₀ = 5 N); "
        "`growth`: |χ − χ₀| of a tick over that of the tick before, while the tip touches.\n\n"
        "| ε | χ of the first ticks [N] | growth per tick | " + HEAD + "\n"
        "|---:|---|---|---:|---:|---:|---:|---:|---|---|\n" + "\n".join(paper) + "\n")
    OUT.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
