"""Hybrid cycles on a real contact: law (10) on MuJoCo's soft, unilateral, frictional contact.

The bundled wall scenario (``examples/scenarios/wall_two_link.toml``: the two-link arm's tip on
the wall x = 0.6 m, three heights, 5/10/5 N) runs through the servo API on MuJoCo with a plane
and a sphere on the tip (:class:`cyclic_arm.sim.plants.contact.PlaneContact`), the force read
after each step and fed back one tick later. It is run for contact stiffnesses (``solref``
time constants 0.005, 0.02 (MuJoCo's default) and 0.1 s), friction 0 and 0.5, ε = 1e-3 and
1e-2, and for a contact whose impedance d (``solimp``) is 1e-4, next to our ideal bilateral
plant on the same cycle. The first ticks' force readings show the force loop's gain per tick.
Writes ``docs/generated/mujoco_contact.md``.

    python benchmarks/mujoco_contact.py [--cycles 40]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from cyclic_arm.scenario import load_scenario
from cyclic_arm.scenario.build import build_hybrid
from cyclic_arm.sim.hybrid import simulate_hybrid
from cyclic_arm.sim.plants.contact import DEFAULT_SOLIMP, PlaneContact
from cyclic_arm.sim.plants.mujoco import MuJoCoPlant
from cyclic_arm.sim.ticks import simulate_hybrid_on

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "examples" / "scenarios" / "wall_two_link.toml"
OUT = ROOT / "docs" / "generated" / "mujoco_contact.md"
TIMECONSTS = (0.005, 0.02, 0.1)
FRICTIONS = (0.0, 0.5)
EPSILONS = (1e-3, 1e-2)
LOW_IMPEDANCE = (1e-4, 1e-4, 0.001, 0.5, 2.0)


def _setup():
    return build_hybrid(load_scenario(SCENARIO))


def run(tc: float, friction: float, eps: float, cycles: int, solimp=DEFAULT_SOLIMP) -> dict:
    """One MuJoCo run; the force readings of its first ticks are kept."""
    robot, ctrl, kw = _setup()
    true = kw["constraint"]
    contact = PlaneContact("tip", tuple(true.normal), true.offset, solref=(tc, 1.0), solimp=solimp,
                           friction=friction)
    readings: list[float] = []
    original = MuJoCoPlant.force

    def recorded(self):
        chi = original(self)
        if len(readings) < 2000:
            readings.append(float(chi[0]))
        return chi

    MuJoCoPlant.force = recorded
    try:
        t0 = time.perf_counter()
        res = simulate_hybrid_on("mujoco", robot, ctrl, true, contact=contact, cycles=cycles, eps=eps, dt=kw["dt"],
                                 disturbance=kw.get("disturbance"))
        wall = time.perf_counter() - t0
    finally:
        MuJoCoPlant.force = original
    first = readings[:5]  # the first is read at the end of the settle phase, under the holding torque
    return {"res": res, "wall": wall, "first": first}


def ideal(eps: float, cycles: int) -> dict:
    robot, ctrl, kw = _setup()
    args = {**kw, "cycles": cycles, "eps": eps}
    return {"res": simulate_hybrid(robot, ctrl, **{k: v for k, v in args.items() if k != "controller"})}


def _row(label: str, tc: str, fr: str, eps: float, out: dict) -> str:
    res = out["res"]
    done = res.errors["tangent"].shape[0]
    tan = float(res.errors["tangent"][-1].max()) if done else float("nan")
    force = float(res.errors["force"][-1].max()) if done else float("nan")
    met = done > 0 and tan < 1e-4 and force < 0.05 and not res.diverged
    ticks = res.meta.get("servo", {}).get("ticks", "")
    first = ", ".join(f"{x:.4g}" for x in out.get("first", []))
    why = res.stop_reason or ""
    return (f"| {label} | {tc} | {fr} | {eps:g} | {done} | {tan:.3g} | {force:.3g} | {ticks} | {first} | "
            f"{'yes' if met else 'no'} | {why} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=40)
    args = ap.parse_args()
    rows = []
    for eps in EPSILONS:
        rows.append(_row("ideal bilateral (ours)", "rigid", "0", eps, ideal(eps, args.cycles)))
        for tc in TIMECONSTS:
            for fr in FRICTIONS:
                rows.append(_row("MuJoCo", f"{tc:g}", f"{fr:g}", eps, run(tc, fr, eps, args.cycles)))
        rows.append(_row("MuJoCo, d = 1e-4", "0.02", "0", eps, run(0.02, 0.0, eps, args.cycles, LOW_IMPEDANCE)))
    head = ("| plant | solref time constant [s] | friction | ε | cycles done | tangent error [rad] | "
            "force error [N] | ticks | χ of the first ticks [N] | target met | stop |\n"
            "|---|---:|---:|---:|---:|---:|---:|---:|---|---|---|")
    text = (f"# Law (10) on a real contact (MuJoCo)\n\n`python benchmarks/mujoco_contact.py --cycles {args.cycles}`: "
            "the wall scenario (5/10/5 N, three tip heights), the force fed back one tick late. Target: force error "
            "< 0.05 N and tangent error < 1e-4 after the cycles. The errors are those of the last completed cycle; "
            "`χ of the first ticks` are the force readings of the first ticks of the cycle (χ₀ = 5 N; the first "
            "is read at the end of the 1 s settle, which with friction may not reach χ₀: the tip sticks against "
            "the 1/ε joint damping).\n\n"
            f"{head}\n" + "\n".join(rows) + "\n")
    OUT.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
