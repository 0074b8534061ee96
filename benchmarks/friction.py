"""Hybrid cycles on a wall with Coulomb friction: our plant, MuJoCo and Drake, side by side.

The bundled wall scenario (``examples/scenarios/wall_two_link.toml``: the two-link arm's tip on
the wall x = 0.6 m, three heights, unequal forces 5/10/5 N, a T-periodic disturbance, ε = 1e-3,
dt = 1e-3 s) for ``--cycles`` cycles at each friction coefficient μ of ``--mu``, on:

- our ideal plant with ``[constraint] coulomb = μ`` (a rigid bilateral wall; Coulomb friction
  regularised below 1 mm/s);
- MuJoCo's soft contact (its default solref and solimp), on the pyramidal cone and on the
  elliptic cone with ``impratio`` = 10;
- Drake's point contact (stiffness 2.5e4 N/m, Hunt–Crossley dissipation 10 s/m) with each
  discrete contact approximation; TAMSI, which takes the joint damping D = 1/ε explicitly, is
  refused at ε = 1e-3 (the refusal's line is the cell) and also run at ε = 5e-3, within its bound;
- with ``--feedforward``, instead: law (10) with k = 0.5 of the tangential reaction read one tick
  late fed forward (``[controller] tangential_feedforward``), on our plant and on Drake's "lagged"
  contact at 1e5 N/m with its stiction tolerance (the slip speed at the edge of the friction
  cone, which sets the slope of friction near rest) at Drake's default 1e-4 m/s, at our plant's
  v_s = 1e-3 m/s and at 1e-2 m/s, and the last without the feed-forward (k = 0).

Every run records every tick. Per cell: the last cycle's tangent [rad] and force [N] errors;
the first cycle from which both stay below 1e-4 rad and 0.05 N to the end; the fraction of ticks
with the tip off the surface (a zero or negative force reading; on our bilateral plant a pull);
and the mean normal speed |n'ṗ| of the tip against its mean sliding speed |ṗ − n n'ṗ| [mm/s],
the measure of the lifting. Writes ``docs/generated/friction.md`` (``--out``).

    python benchmarks/friction.py [--cycles 40] [--mu 0 0.3 0.5 1] [--out docs/generated/friction.md]
    python benchmarks/friction.py --feedforward --mu 0.5 1 --out docs/generated/friction_feedforward.md
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from cyclic_arm import simulate
from cyclic_arm.constraint.reaction import CoulombFriction
from cyclic_arm.errors import ConfigError
from cyclic_arm.io import atomic_write_bytes
from cyclic_arm.scenario import load_scenario
from cyclic_arm.scenario.build import build
from cyclic_arm.sim.plants import DrakePlant, MuJoCoPlant, PinocchioPlant, PlaneContact

ROOT = Path(__file__).resolve().parent.parent
SCENARIO = ROOT / "examples" / "scenarios" / "wall_two_link.toml"
OUT = ROOT / "docs" / "generated" / "friction.md"
TAN_TARGET, FORCE_TARGET = 1e-4, 0.05  # rad, N
TAMSI_EPS = 5e-3  # within TAMSI's explicit damping bound on this arm (dt max eig(B^-1 D) = 1.3 at the points)
FF_GAIN = 0.5  # k of the feed-forward rows: the middle of the window measured on our plant (docs/servo.md)
FF_STIFFNESS = 1e5  # N/m of the feed-forward rows' Drake contact
OUT_FF = ROOT / "docs" / "generated" / "friction_feedforward.md"


def _setup():
    b = build(load_scenario(SCENARIO))
    return b.robot, b.controller, b.plant.constraint, b.options, b.disturbance


def _plants(mu: float, true, feedforward: bool = False) -> list[tuple[str, float | None, object, float]]:
    """(row name, ε or None for the scenario's, plant, feed-forward gain k) of every engine at μ."""

    def plane(**kw) -> PlaneContact:
        return PlaneContact(true.frame, tuple(np.asarray(true.normal, float)), float(true.offset), friction=mu, **kw)

    ours = PinocchioPlant(constraint=true, tangential=CoulombFriction(true, mu) if mu > 0 else None)
    if feedforward:
        k = FF_GAIN

        def lagged(stiction: float) -> DrakePlant:
            return DrakePlant(contact=plane(contact_stiffness=FF_STIFFNESS, stiction_tolerance=stiction))

        return [
            (f"ours, coulomb, k = {k:g}", None, ours, k),
            *(
                (f"Drake lagged 1e5 N/m, stiction {vs:g} m/s, k = {k:g}", None, lagged(vs), k)
                for vs in (1e-4, 1e-3, 1e-2)
            ),
            ("Drake lagged 1e5 N/m, stiction 0.01 m/s, k = 0", None, lagged(1e-2), 0.0),
        ]
    drake = [
        (f"Drake {a}", None, DrakePlant(contact=plane(approximation=a)), 0.0)
        for a in ("lagged", "similar", "sap", "tamsi")
    ]
    return [
        ("ours, coulomb", None, ours, 0.0),
        *drake[:2],
        ("MuJoCo pyramidal", None, MuJoCoPlant(contact=plane(cone="pyramidal")), 0.0),
        ("MuJoCo elliptic, impratio 10", None, MuJoCoPlant(contact=plane(cone="elliptic", impratio=10.0)), 0.0),
        *drake[2:],
        (f"Drake tamsi, eps = {TAMSI_EPS:g}", TAMSI_EPS, DrakePlant(contact=plane(approximation="tamsi")), 0.0),
    ]


def _speeds(robot, true, res, first: float) -> dict[str, float]:
    """The share of ticks off the surface and the mean normal and sliding speeds [mm/s], over the run and over
    its first interval (t < ``first`` [s]: the same plan from the same start on every plant, before any failure)."""
    tr = res.trajectory
    if tr is None or len(tr.t) == 0:
        return dict.fromkeys(("off", "vn", "vt", "off1", "vn1", "vt1"), float("nan"))
    n = np.asarray(true.normal, float)
    vn, vt = np.empty(len(tr.t)), np.empty(len(tr.t))
    for i, (q, v) in enumerate(zip(tr.q, tr.v, strict=True)):
        pdot = robot.frame_jacobian(q, true.frame)[:3] @ v
        vn[i] = n @ pdot
        vt[i] = np.linalg.norm(pdot - n * vn[i])
    off = np.asarray(tr.chi)[:, 0] <= 0.0
    early = np.asarray(tr.t) < first
    return {
        "off": float(np.mean(off)),
        "vn": 1e3 * float(np.mean(np.abs(vn))),
        "vt": 1e3 * float(np.mean(vt)),
        "off1": float(np.mean(off[early])),
        "vn1": 1e3 * float(np.mean(np.abs(vn[early]))),
        "vt1": 1e3 * float(np.mean(vt[early])),
    }


def _errors(res) -> tuple[int, float, float, int | None]:
    """(cycles done, last cycle's tangent and force errors, first cycle from which both stay on target)."""
    done = res.errors["tangent"].shape[0]
    if not done:
        return 0, float("nan"), float("nan"), None
    tan, force = res.errors["tangent"].max(axis=1), res.errors["force"].max(axis=1)
    ok = (tan < TAN_TARGET) & (force < FORCE_TARGET)
    if res.diverged or not ok[-1]:
        return done, float(tan[-1]), float(force[-1]), None
    bad = np.nonzero(~ok)[0]
    return done, float(tan[-1]), float(force[-1]), int(bad[-1]) + 2 if bad.size else 1


def run_cell(name: str, mu: float, eps: float | None, plant, cycles: int, k: float = 0.0) -> dict:
    """One run of the wall cycle on ``plant``, feed-forward gain ``k``, every tick recorded; its row's numbers."""
    robot, ctrl, true, options, disturbance = _setup()
    ctrl.tangential_feedforward = k
    options = options.replace(cycles=cycles, record=True, record_every=1, **({"eps": eps} if eps else {}))
    t0 = time.thread_time()
    try:
        res = simulate(robot, ctrl, options, plant=plant, disturbance=disturbance)
    except ConfigError as err:
        return {"name": name, "mu": mu, "refused": str(err.message)}
    except RuntimeError as err:  # an engine that gives up mid-run: its first line is the cell
        return {"name": name, "mu": mu, "refused": f"failed: {str(err).splitlines()[0]}"}
    cpu = time.thread_time() - t0
    done, tan, force, first = _errors(res)
    speeds = _speeds(robot, true, res, float(ctrl.durations[0]))
    out = {
        "name": name,
        "mu": mu,
        "done": done,
        "tan": tan,
        "force": force,
        "first": first,
        **speeds,
        "cpu": cpu,
        "steps": res.steps,
        "stop": res.stop_reason or "",
    }
    print(
        f"{name:34s} mu={mu:g}: {done} cycles, {tan:.3g} rad, {force:.3g} N, first {first}, "
        + ", ".join(f"{k} {v:.3g}" for k, v in speeds.items())
        + f", {cpu:.0f} s  {out['stop']}",
        flush=True,
    )
    return out


def _cell(out: dict) -> str:
    if "refused" in out:
        return f"| {out['name']} | {out['mu']:g} | refused: {out['refused']} | | | | | | | |"
    met = out["first"] is not None
    fault = out["stop"].split("; the tip was")[0]  # the shares off the surface are the columns

    def speeds(vn: float, vt: float) -> str:
        return f"{vn:.3g} / {vt:.3g} ({vn / vt:.2g})" if vt > 0 else "–"

    return (
        f"| {out['name']} | {out['mu']:g} | {out['done']} | {out['tan']:.2g} | {out['force']:.2g} | "
        f"{out['first'] if met else '–'} | {100 * out['off1']:.1f} / {100 * out['off']:.1f} | "
        f"{speeds(out['vn1'], out['vt1'])} | {speeds(out['vn'], out['vt'])} | {fault} |"
    )


HEAD = (
    "| plant | μ | cycles done | tangent error [rad] | force error [N] | on target from cycle | "
    "ticks off the surface, first interval / run [%] | normal / sliding speed, first interval [mm/s] (ratio) | "
    "the same, run | stop |\n"
    "|---|---|---|---|---|---|---|---|---|---|"
)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cycles", type=int, default=40)
    ap.add_argument("--mu", type=float, nargs="+", default=[0.5, 1.0, 0.3, 0.0])  # the must-show μ first
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--cells", type=Path, help="a JSON of the cells to write (--save-cells) instead of running")
    ap.add_argument("--save-cells", type=Path, help="also write the cells as JSON here")
    ap.add_argument(
        "--feedforward",
        action="store_true",
        help="the rows of law (10) with the tangential feed-forward (default --out: " + str(OUT_FF) + ")",
    )
    args = ap.parse_args()
    out = args.out if args.out != OUT or not args.feedforward else OUT_FF
    if args.cells is not None:
        _write(out, json.loads(args.cells.read_text()), args.cycles, args.feedforward)
        return
    _, _, true, _, _ = _setup()
    cells = []
    for mu in args.mu:
        for name, eps, plant, k in _plants(mu, true, args.feedforward):
            cells.append(run_cell(name, mu, eps, plant, args.cycles, k))
            if args.save_cells is not None:  # after every cell: a long run interrupted keeps what it measured
                atomic_write_bytes(args.save_cells, json.dumps(cells, indent=1).encode())
            _write(out, cells, args.cycles, args.feedforward)


def _write(out: Path, cells: list[dict], cycles: int, feedforward: bool = False) -> None:
    """The table of ``cells``, ordered by plant and μ, to ``out``."""
    order = [name for name, _, _, _ in _plants(0.0, _setup()[2], feedforward)]
    rows = sorted(cells, key=lambda c: (order.index(c["name"]), c["mu"]))
    title = "with the tangential feed-forward" if feedforward else "our plant, MuJoCo, Drake"
    flag = " --feedforward --mu " + " ".join(f"{m:g}" for m in sorted({c["mu"] for c in cells})) if feedforward else ""
    text = (
        f"# Hybrid cycles with Coulomb friction: {title}\n\n"
        f"Generated by `python benchmarks/friction.py{flag} --cycles {cycles}`: the wall scenario "
        f"`examples/scenarios/wall_two_link.toml` (5/10/5 N, its disturbance, ε = 1e-3 unless stated, dt = "
        f"1e-3 s), {cycles} cycles, every tick recorded. Target: 1e-4 rad and 0.05 N. Errors are the last "
        'cycle\'s; "on target from" is the first cycle from which both stay on target to the end. A tick is '
        "off the surface when the force reading is ≤ 0. The speeds are the tip's mean |n'ṗ| and mean "
        "|ṗ − n n'ṗ|, over the first interval (0–1 s: the same plan from the same start on every plant, "
        "before any run fails) and over the whole run.\n\n" + HEAD + "\n" + "\n".join(map(_cell, rows)) + "\n"
    )
    atomic_write_bytes(out, (text + (_conclusion_ff(rows) if feedforward else _conclusion(rows))).encode())


def _conclusion_ff(cells: list[dict]) -> str:
    """The reading of the feed-forward table, its numbers taken from ``cells``."""
    ran = [c for c in cells if "refused" not in c]
    on = [f"{c['name']} at μ = {c['mu']:g} (from cycle {c['first']})" for c in ran if c["first"] is not None]
    off = [
        f"{c['name']} at μ = {c['mu']:g}: "
        + (f"{c['tan']:.2g} rad / {c['force']:.2g} N after {c['done']} cycles" if c["done"] else "no cycle completed")
        + (f" ({c['stop'].split(';')[0]})" if c["stop"] else "")
        for c in ran
        if c["first"] is None
    ]
    lines = [
        "",
        "## Reading",
        "",
        f"- On target after the run: {', '.join(on) if on else 'none'}.",
        f"- Off target: {'; '.join(off) if off else 'none'}.",
        "",
        "Drake's stiction tolerance v_s is the slip speed at which its regularised friction reaches μχ: "
        "near rest friction is a viscous term of slope μχ/v_s, the quantity that sets the predictor "
        'Π = ε μ |χ| ℓ² / (v_s Q) of docs/servo.md ("Coulomb friction on a surface"). Our plant\'s v_s is '
        "1e-3 m/s.",
        "",
    ]
    return "\n".join(lines)


def _conclusion(cells: list[dict]) -> str:
    """The reading of the table, its numbers taken from ``cells``."""
    ran = [c for c in cells if "refused" not in c]
    on = [f"{c['name']} at μ = {c['mu']:g}" for c in ran if c["first"] is not None]
    lines = ["", "## Reading", "", f"- On target after the run: {', '.join(on) if on else 'none'}."]
    for name in dict.fromkeys(c["name"] for c in ran):
        fr = [c for c in ran if c["name"] == name and c["mu"] > 0 and c["vt1"] > 0]
        if not fr:
            continue
        off = [100 * c["off1"] for c in fr]
        ratio = [c["vn1"] / c["vt1"] for c in fr]
        failed = [f"{c['mu']:g}" for c in fr if c["first"] is None]
        mus = ", ".join(f"{c['mu']:g}" for c in fr)
        lines.append(
            f"- {name}, sliding (μ = {mus}): off the surface on "
            f"{min(off):.0f}–{max(off):.0f} % of the first interval's ticks, normal speed "
            f"{min(ratio):.2g}–{max(ratio):.2g} of the sliding speed; misses the target at μ = "
            f"{', '.join(failed) or 'none'}."
        )
    lines += [
        "",
        "Which engine's friction is fit for force cycles: the one that keeps a sliding tip on the surface, "
        "so that the force the law reads is the normal load and not a hop. Measured over the first interval "
        '(the same plan, the same start on every plant, before any run fails), Drake\'s "lagged" '
        "approximation is that engine at ε = 1e-3, as TAMSI is at ε = 5e-3 (it takes the joint damping "
        "explicitly and is refused at 1e-3): their normal speed is the one they have without friction. "
        'MuJoCo (either cone) and Drake\'s SAP and "similar" convex approximations lift the tip, more as μ '
        "grows. A contact that does not lift is necessary, not sufficient: with sliding "
        "friction the cycle's law misses the target on every plant here, our rigid wall included, so the law "
        "must change (a tangential reaction the update law does not see at the points), not the engine. "
        "The changed law, k = 0.5 of the tangential reading fed forward, is measured in "
        "docs/generated/friction_feedforward.md (`--feedforward`).",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    main()
