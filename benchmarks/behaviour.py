"""Record, or compare against a record, the numbers of a fixed set of runs.

The set: the default scenario with its disturbance, on our plant and on MuJoCo, three bundled
scenarios (``wall_two_link`` as joint points, kept here, ``panda_table``, ``ur5_cycle``), the wall on
MuJoCo's frictionless contact (``wall_two_link_mujoco``), ``cyclic-arm paper`` and a small sweep.
Every run goes through the installed ``cyclic-arm`` command, so the record does not depend on
where the code lives inside the package: it is what a refactor must keep.

    python benchmarks/behaviour.py record docs/generated/behaviour.json
    python benchmarks/behaviour.py compare docs/generated/behaviour.json

``compare`` prints, per run, the largest absolute and relative difference of every
number, and exits 1 when one differs by more than rounding (``--atol``, ``--rtol``).
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "examples" / "scenarios"

#: keys of summary.json that are numbers of the run (not wall times or names)
SUMMARY_KEYS = ("cycles", "errors", "final", "steps", "limit_violation", "slow_radius",
                "max_constraint_violation", "diverged")

#: The wall scenario as it was recorded (joint points; the bundled file now gives tip heights).
WALL = """
# The paper's two-link arm with its tip on a vertical wall, the plane x = 0.6 m (Section 3):
# hybrid force/position cycle through three tip heights (about 0.3, 0.6 and 0.45 m)
# pressing with 5, 10 and 5 N, under a T-periodic disturbance torque.

[robot]
name = "two_link_paper"

[constraint]
kind = "plane"
frame = "tip"
normal = [-1.0, 0.0, 0.0]   # points from the wall towards the arm: chi > 0 is a push on the wall
offset = -0.6               # m: normal . p = offset, i.e. x = 0.6 m
# friction = 0.5            # N s/m, viscous friction along the wall (optional)

[cycle]
points = [[-0.983, 1.885], [-0.106, 1.231], [-0.558, 1.612]]   # rad, projected onto the wall
durations = [1.0, 1.0, 1.0]                                    # s
forces = [5.0, 10.0, 5.0]                                      # N, normal force at each point

[controller]
eps = 1e-3
gain = 0.5
basis = "poly3"     # lambda = poly3 on zeta, mu = 6 t (delta - t) / delta^3 on chi
law = "paper"

[disturbance]       # T-periodic joint torque [N m]
amplitude = [0.5, 0.3]
offset = [0.0, 0.2]

[simulation]
cycles = 40
dt = 1e-3
initial_offset = [0.05, -0.05]   # rad from the last point, then projected onto the wall
"""

SWEEP = """
[robot]
name = "two_link_paper"

[cycle]
points = [[0.7853981633974483, -0.7853981633974483], [0.7853981633974483, 0.0], [0.0, 0.0]]
durations = [1.0, 1.0, 1.0]

[controller]
law = "paper"

[simulation]
cycles = 12
dt = 1e-3
initial_offset = [0.05, -0.05]

[sweep]
eps = [1e-3, 3e-3]
gain = [0.5, 1.0]
"""


def _cli(*args: str) -> None:
    proc = subprocess.run(["cyclic-arm", *args], capture_output=True, text=True)
    if proc.returncode not in (0, 3):
        raise SystemExit(f"cyclic-arm {' '.join(args)} exited {proc.returncode}:\n{proc.stderr}")


def _summary(path: Path) -> dict:
    summ = json.loads(path.read_text())
    return {k: summ[k] for k in SUMMARY_KEYS if k in summ}


def _sweep_rows(path: Path) -> list[dict]:
    keep = ("eps", "gain", "basis", "cycles", "final_position", "final_velocity", "final_acceleration", "rate",
            "cycles_to_1e-6", "slow_radius", "diverged")
    with path.open() as fh:
        rows = [{k: row[k] for k in keep if k in row} for row in csv.DictReader(fh)]
    return sorted(rows, key=lambda r: (r.get("eps"), r.get("gain"), r.get("basis")))


def record_all() -> dict:
    """Run the fixed set and return its numbers."""
    out: dict[str, object] = {}
    with tempfile.TemporaryDirectory() as tmp:
        t = Path(tmp)
        (t / "wall_two_link.toml").write_text(WALL)
        runs = {"demo": ("demo",), "demo_mujoco": ("demo", "--plant", "mujoco"),
                "wall_two_link": ("run", str(t / "wall_two_link.toml")),
                **{name: ("run", str(SCENARIOS / f"{name}.toml"))
                   for name in ("panda_table", "ur5_cycle", "wall_two_link_mujoco")}}
        for name, args in runs.items():
            t0 = time.perf_counter()
            _cli(*args, "--out", str(t / name))
            out[name] = _summary(t / name / "summary.json")
            print(f"{name}: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        t0 = time.perf_counter()
        _cli("paper", "--out", str(t / "paper"))
        out["paper"] = json.loads((t / "paper" / "summary.json").read_text())
        print(f"paper: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
        (t / "sweep.toml").write_text(SWEEP)
        t0 = time.perf_counter()
        _cli("sweep", str(t / "sweep.toml"), "--out", str(t / "sweep"), "--workers", "1")
        out["sweep"] = _sweep_rows(t / "sweep" / "sweep.csv")
        print(f"sweep: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    return out


def _numbers(obj, prefix=""):
    """Flatten to (path, value) pairs; strings are kept as they are, wall times left out."""
    if isinstance(obj, dict):
        for k in sorted(obj):
            if "wall_time" not in k:
                yield from _numbers(obj[k], f"{prefix}.{k}" if prefix else k)
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _numbers(v, f"{prefix}[{i}]")
    else:
        yield prefix, obj


def _as_float(v):
    if isinstance(v, bool) or v is None:
        return v
    try:
        return float(v)
    except (TypeError, ValueError):
        return v


def compare(old: dict, new: dict, atol: float, rtol: float) -> bool:
    """Print the differences run by run; True when all agree to rounding."""
    ok = True
    for run in old:
        a, b = dict(_numbers(old[run])), dict(_numbers(new.get(run, {})))
        if set(a) != set(b):
            print(f"{run}: keys differ: missing {sorted(set(a) - set(b))[:5]}, new {sorted(set(b) - set(a))[:5]}")
            ok = False
            continue
        worst_abs, worst_rel, identical, bad = 0.0, 0.0, True, []
        for key in a:
            x, y = _as_float(a[key]), _as_float(b[key])
            if isinstance(x, float) and isinstance(y, float):
                d = abs(x - y) if np.isfinite(x) or np.isfinite(y) else 0.0
                identical &= x == y or (np.isnan(x) and np.isnan(y))
                worst_abs = max(worst_abs, d)
                worst_rel = max(worst_rel, d / max(abs(x), 1e-300))
                if d > atol + rtol * abs(x):
                    bad.append(key)
            elif x != y:
                identical = False
                bad.append(key)
        ok &= not bad
        verdict = "identical" if identical else ("agree" if not bad else f"DIFFER at {bad[:4]}")
        print(f"{run:>14}: {len(a):5d} numbers, max |Δ| {worst_abs:.3g}, max rel {worst_rel:.3g}: {verdict}")
    return ok


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("mode", choices=("record", "compare"))
    p.add_argument("file", type=Path)
    p.add_argument("--atol", type=float, default=1e-12, help="absolute tolerance of compare")
    p.add_argument("--rtol", type=float, default=1e-9, help="relative tolerance of compare")
    args = p.parse_args()
    numbers = record_all()
    if args.mode == "record":
        args.file.parent.mkdir(parents=True, exist_ok=True)
        args.file.write_text(json.dumps(numbers, indent=1) + "\n")
        print(f"wrote {args.file}")
        return 0
    return 0 if compare(json.loads(args.file.read_text()), numbers, args.atol, args.rtol) else 1


if __name__ == "__main__":
    sys.exit(main())
