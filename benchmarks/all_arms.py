"""Every fixed-base arm of example-robot-data: does it load, and does its cycle converge?

For each name that ``cyclic-arm robots`` lists as a fixed-base arm that loads (as it is, or
with the joints it names locked: mimic joints with their drivers, joints that move no mass),
one scenario is built the way a user would write it and run through
:func:`cyclic_arm.scenario.run_scenario`:

* the home pose is the loader's reference configuration (``wrapper.q0``, from the SRDF) in
  joint coordinates (a continuous joint's (cos θ, sin θ) as θ in (−π, π]), with the locked
  joints dropped. A revolute joint whose home angle lies outside its limits by whole turns
  (kinova's joint 3 is given as −π/2 against limits [0.33, 5.95]) is moved by 2π into them; a
  home closer than ``AMPLITUDE + MARGIN`` to a limit is moved inwards to that distance, so
  that every point stays inside the limits;
* three points within ±``AMPLITUDE`` (0.2 rad, or 0.2 m on a prismatic joint, at most a
  quarter of a finite range) of the home pose, drawn with a fixed seed, 1 s intervals,
  gravity on, poly3, start 0.05 rad (or a tenth of the amplitude) off the last point;
* law ``internal-state`` (law (5) with E = I planned from the inner loop's own integrator
  states): it converges in the fewest cycles and admits the largest ε of the laws that need
  no model (docs/laws.md), and its slow closed loop is deadbeat, so the rate is set by ε;
* ``eps = "auto"``: the fraction of ``check``'s predicted largest ε that ``resolve_eps`` takes.

The table reports the original model's nq/nv (before the continuous joints are unwrapped
and joints locked), the locked joints, ε, cycles to a position error below 1e-6 rad and the
final error after 40 cycles. Writes docs/generated/all_arms.md (``--json`` keeps the rows).

    PYTHONPATH=. python benchmarks/all_arms.py                  # all arms, a few minutes
    PYTHONPATH=. python benchmarks/all_arms.py --arms kinova ur10
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from functools import cache
from pathlib import Path

import numpy as np

from cyclic_arm.control.epsilon_limit import SEARCH_RANGE
from cyclic_arm.robot import available_robots
from cyclic_arm.robot.catalog import LOCKS_GROUP, _example_locks, _example_urdf
from cyclic_arm.robot.joints import joint_coordinates
from cyclic_arm.scenario import parse_scenario, run_scenario

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "generated" / "all_arms.md"

TOL = 1e-6  # rad: the position error a converged cycle must reach
CYCLES = 40
DT = 1e-3  # s
DURATION = 1.0  # s, each interval
AMPLITUDE = 0.2  # rad (m on a prismatic joint): points within this of the home pose
MARGIN = 0.05  # rad (m): kept between a point and a finite limit
START = 0.05  # rad: offset of the start from the last point
LAW = "internal-state"
SEED = 17


@cache
def arms() -> list[tuple[str, tuple[str, ...]]]:
    """(name, joints to lock) of every example-robot-data arm that loads, in listing order."""
    groups = available_robots()
    out = [(n, ()) for n in groups["example-robot-data"]]
    for entry in groups[LOCKS_GROUP]:
        name = entry.split(" ", 1)[0]
        locks: list[str] = []
        for part in _example_locks(name).split("; "):
            locks += [j.strip() for j in part.removeprefix("lock ").split(":", 1)[0].split(",")]
        out.append((name, tuple(locks)))
    return sorted(out)


def home_pose(robot, full, q0: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """(home θ, amplitude per joint, notes) of ``robot`` from the loader's ``q0`` of its full model ``full``.

    Zero-span joints (limits [a, a]) keep the full amplitude: their points fall outside the
    limits, and the scenario's limit check says so.
    """
    theta_full = joint_coordinates(full, np.asarray(q0, float))
    keep = [full.joints[full.getJointId(j)].idx_v for j in robot.joint_names]
    home = theta_full[keep].copy()
    lo, hi = robot.lower, robot.upper
    notes = []
    amp = np.full(robot.nv, AMPLITUDE)
    for i, j in enumerate(robot.joint_names):
        span = hi[i] - lo[i]
        if not (np.isfinite(span) and span > 0):
            continue
        amp[i] = min(AMPLITUDE, 0.25 * span)
        revolute = robot.model.joints[robot.model.getJointId(j)].shortname().startswith("JointModelR")
        if revolute and not lo[i] <= home[i] <= hi[i]:
            turns = np.round((0.5 * (lo[i] + hi[i]) - home[i]) / (2 * np.pi))
            if lo[i] <= home[i] + 2 * np.pi * turns <= hi[i]:
                home[i] += 2 * np.pi * turns
                notes.append(f"{j} home {turns:+.0f}·2π")
        inner_lo, inner_hi = lo[i] + amp[i] + MARGIN, hi[i] - amp[i] - MARGIN
        if inner_lo <= inner_hi and not inner_lo <= home[i] <= inner_hi:
            moved = float(np.clip(home[i], inner_lo, inner_hi))
            notes.append(f"{j} home {home[i]:.3g}→{moved:.3g}")
            home[i] = moved
    return home, amp, notes


def scenario_text(robot_line: str, locked: tuple[str, ...], points: np.ndarray, offset: np.ndarray) -> str:
    """The TOML of an arm's scenario, as a user would write it (``robot_line``: its name or urdf key)."""

    def vec(v) -> str:
        return "[" + ", ".join(repr(float(x)) for x in v) + "]"

    lock = "" if not locked else "locked_joints = [" + ", ".join(f'"{j}"' for j in locked) + "]\n"
    return (
        f"[robot]\n{robot_line}\n{lock}gravity = true\n\n"
        f"[cycle]\npoints = [{', '.join(vec(p) for p in points)}]\n"
        f"durations = [{DURATION}, {DURATION}, {DURATION}]\n\n"
        f'[controller]\neps = "auto"\nlaw = "{LAW}"\nbasis = "poly3"\n\n'
        f"[simulation]\ncycles = {CYCLES}\ndt = {DT}\ninitial_offset = {vec(offset)}\n"
    )


def _widened_urdf(urdf: Path, joints: list[str], out_dir: Path) -> Path:
    """A copy of ``urdf`` in ``out_dir`` whose ``joints`` have position limits ±π."""
    import xml.etree.ElementTree as ET

    tree = ET.parse(urdf)
    for joint in tree.getroot().findall("joint"):
        limit = joint.find("limit")
        if joint.get("name") in joints and limit is not None:
            limit.set("lower", repr(-np.pi))
            limit.set("upper", repr(np.pi))
    path = out_dir / urdf.name
    tree.write(path)
    return path


def _run(row: dict, text: str, name: str) -> dict:
    """Run the scenario ``text`` and put its numbers into ``row``."""
    t0 = time.perf_counter()
    try:
        res = run_scenario(parse_scenario(text, name=name))
    except Exception as exc:  # what a user would see
        row.update(error=f"{type(exc).__name__}: {exc}")
        return row
    err = res.max_errors()[:, 0]
    below = np.flatnonzero(err < TOL)
    auto = res.meta.get("eps_auto", {})
    row.update(
        eps=float(auto.get("eps", np.nan)),
        predicted_limit=float(auto.get("predicted_limit", np.nan)),
        cycles=int(res.cycles),
        cycles_to=int(below[0] + 1) if below.size else None,
        final=float(err[-1]) if err.size else None,
        first=float(err[0]) if err.size else None,
        diverged=bool(res.diverged),
        stop_reason=res.stop_reason,
        seconds=time.perf_counter() - t0,
    )
    return row


def run_arm(name: str, locked: tuple[str, ...]) -> list[dict]:
    """The rows of one arm: its scenario; and, when its URDF gives a joint no range, the run on a copy with ±π."""
    import example_robot_data as erd

    from cyclic_arm.robot import load_robot

    row: dict = {"arm": name, "locked": list(locked)}
    try:
        wrapper = erd.load(name)
        robot = load_robot(name, locked_joints=list(locked))
    except Exception as exc:
        row.update(error=f"does not load: {exc}")
        return [row]
    full = wrapper.model
    home, amp, notes = home_pose(robot, full, wrapper.q0)
    rng = np.random.default_rng(SEED)
    draw = rng.uniform(-1.0, 1.0, size=(3, robot.nv))
    offset_sign = np.where(np.arange(robot.nv) % 2 == 0, 1.0, -1.0)
    twins = [n for n, _ in arms() if n != name and _example_urdf(n) == _example_urdf(name)]
    if twins:  # e.g. example-robot-data 5.0's ur3 loader reads ur5_robot.urdf
        notes = [*notes, f"same URDF as {', '.join(twins)} ({_example_urdf(name).name})"]
    row.update(nq=full.nq, nv=full.nv, n=robot.nv, notes=notes, continuous=list(robot.continuous_joints))
    points = home + draw * amp
    rows = [
        _run(row, scenario_text(f'name = "{name}"', locked, points, np.minimum(START, 0.25 * amp) * offset_sign), name)
    ]
    stuck = [j for i, j in enumerate(robot.joint_names) if not robot.upper[i] > robot.lower[i]]
    if stuck:
        row["notes"] = [*notes, f"URDF limits give {', '.join(stuck)} no range"]
        with tempfile.TemporaryDirectory() as tmp:
            urdf = _widened_urdf(Path(wrapper.urdf), stuck, Path(tmp))
            wide = load_robot(str(urdf), locked_joints=list(locked))
            home, amp, notes = home_pose(wide, full, wrapper.q0)
            copy = {
                "arm": f"{name} (URDF copy: limits ±π)",
                "locked": list(locked),
                "nq": full.nq,
                "nv": full.nv,
                "n": wide.nv,
                "notes": notes,
                "continuous": list(wide.continuous_joints),
            }
            points = home + draw * amp
            text = scenario_text(f'urdf = "{urdf}"', locked, points, np.minimum(START, 0.25 * amp) * offset_sign)
            rows.append(_run(copy, text, name))
    return rows


def table(rows: list[dict]) -> str:
    """The Markdown page."""
    lines = [
        "# Every fixed-base arm of example-robot-data",
        "",
        "Generated by `benchmarks/all_arms.py`. Each arm that `cyclic-arm robots` lists as loading "
        "runs one scenario: 3 points within ±0.2 rad (0.2 m, at most a quarter of a finite range) of "
        "the loader's home pose `q0`, δ = 1 s, gravity on, poly3, start 0.05 rad off the last point, "
        f'dt = {DT} s, {CYCLES} cycles, law `{LAW}`, `eps = "auto"` (the fraction of the predicted '
        "largest ε that `resolve_eps` takes). nq/nv are the original model's (a continuous joint has "
        "nq = 2, nv = 1); the arm runs on nv coordinates without the locked joints. *Cycles to 1e-6*: "
        "the first cycle whose largest position error over the points is below 1e-6 rad.",
        "",
        "| arm | nq/nv | locked joints | ε | law | cycles to 1e-6 | final error [rad] | notes |",
        "|---|---|---|---:|---|---:|---:|---|",
    ]
    for r in rows:
        locked = ", ".join(r["locked"]) or "—"
        if "error" in r:
            why = "; ".join([f"not run: {r['error']}", *r.get("notes", [])])
            lines.append(
                f"| {r['arm']} | {r.get('nq', '?')}/{r.get('nv', '?')} | {locked} | — | {LAW} | — | — | {why} |"
            )
            continue
        notes = list(r["notes"])
        moved = [n for n in notes if "→" in n]
        if len(moved) > 2:  # hands and grippers: every finger joint sits at a limit in the home pose
            notes = [n for n in notes if "→" not in n] + [f"home moved off a limit on {len(moved)} joints"]
        if r["continuous"]:
            notes.insert(0, "continuous: " + ", ".join(r["continuous"]))
        if r["diverged"]:
            notes.append(f"diverged: {r['stop_reason']}")
        if r["predicted_limit"] >= SEARCH_RANGE[1]:
            notes.append(f"predicted limit beyond the search range ({SEARCH_RANGE[1]:g})")
        to = r["cycles_to"] if r["cycles_to"] is not None else f"not in {r['cycles']}"
        fin = "—" if r["final"] is None else f"{r['final']:.2g}"
        lines.append(
            f"| {r['arm']} | {r['nq']}/{r['nv']} | {locked} | {r['eps']:.3g} | {LAW} | {to} | {fin} | "
            f"{'; '.join(notes) or '—'} |"
        )
    lines += ["", *summary(rows)]
    return "\n".join(lines) + "\n"


def summary(rows: list[dict]) -> list[str]:
    """The closing lines: how many names converge, and why the others do not."""

    def ok(r: dict) -> bool:
        return "error" not in r and r["final"] is not None and r["final"] < TOL and not r["diverged"]

    names = [r for r in rows if " (URDF copy" not in r["arm"]]
    good = [r for r in names if ok(r)]
    out = [
        f"{len(good)} of {len(names)} names end below {TOL:g} rad within {CYCLES} cycles, "
        f"in {min(r['cycles_to'] for r in good)} to {max(r['cycles_to'] for r in good)} cycles."
    ]
    for r in names:
        if ok(r):
            continue
        copy = next((c for c in rows if c["arm"].startswith(f"{r['arm']} (URDF copy")), None)
        line = f"- {r['arm']}: {r.get('error') or r.get('stop_reason') or 'above the target'}"
        if copy is not None and ok(copy):
            line += (
                f". Its URDF gives the joints the limits [0, 0] (effort and velocity limits 0 too), so no point "
                f"other than the home pose lies inside them; with the limits ±π (a copy of the URDF) it converges in "
                f"{copy['cycles_to']} cycles to {copy['final']:.2g} rad."
            )
        out.append(line)
    out += [
        "",
        f"Law `{LAW}`: law (5) with E = I planned from the inner loop's own integrator states, the law "
        "that needs no model and converges in the fewest cycles (docs/laws.md); its slow closed loop is "
        'deadbeat, so the rate is set by ε alone. `eps = "auto"` takes half the largest ε that `check` '
        "predicts; there the predicted spectral radius of the cycle, computed for kinova, UR10, xarm7 and z1, "
        "is 0.52 to 0.57 (0.68 to 0.75 with law `paper`). Locked: mimic joints with their drivers, and "
        "joints that move no mass (`cyclic-arm robots` names them); continuous joints run free, on their "
        "unwrapped angle.",
    ]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--arms", nargs="*", help="only these names (default: every arm that loads)")
    ap.add_argument("--out", type=Path, default=OUT, help="Markdown file to write")
    ap.add_argument("--json", type=Path, help="also write the rows, as JSON, to this file")
    ap.add_argument("--render", type=Path, help="write the Markdown from rows saved with --json, without running")
    args = ap.parse_args()
    if args.render is not None:
        args.out.write_text(table(json.loads(args.render.read_text())))
        print(f"wrote {args.out}")
        return
    todo = [a for a in arms() if not args.arms or a[0] in args.arms]
    rows = []
    for name, locked in todo:
        for row in run_arm(name, locked):
            rows.append(row)
            print(
                json.dumps({k: row.get(k) for k in ("arm", "n", "eps", "cycles_to", "final", "seconds", "error")}),
                flush=True,
            )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(table(rows))
    if args.json is not None:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
