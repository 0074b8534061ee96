"""How ``cyclic-arm check`` scales with the number of joints, before and after, in one run.

For each model, ``check`` runs in a subprocess of its own (one BLAS thread, so that the
thread's CPU time is the whole work), which reports the thread CPU time of ``main(["check",
SCENARIO])`` (``time.thread_time``: the lazy imports of the command, the robot's load, the
build with ``eps = "auto"``, the plan, the manipulability and the ε scan) and its own peak
resident memory (``VmHWM``). With ``--before DIR`` the same scenario also runs on the code
in DIR (a copy of the package as it was, put first on ``PYTHONPATH``), interleaved with the
work tree's runs, and the two stdout texts are compared byte for byte.

Models: the paper's two-link arm, UR5 and the panda (their example scenarios), and from
example-robot-data tiago_no_hand (12 joints), baxter (15, grippers locked), tiago (48) and
tiago_dual (101), each on the scenario ``benchmarks/all_arms.py`` writes for it (three points
around the home pose, ``eps = "auto"``, law internal-state).

    git worktree add /tmp/old HEAD    # the package as committed, to compare the work tree with
    PYTHONPATH=. python benchmarks/check_scaling.py --before /tmp/old
    PYTHONPATH=. python benchmarks/check_scaling.py --models ur5 tiago --repeats 3

Writes docs/generated/check_scaling.md (``--json`` keeps the rows).
"""

from __future__ import annotations

import argparse
import difflib
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

from cyclic_arm.io import atomic_write_bytes

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "generated" / "check_scaling.md"
MODELS = ["two_link", "ur5", "panda", "tiago_no_hand", "baxter", "tiago", "tiago_dual"]
#: run once per version: minutes each
LONG = ("tiago_dual",)
EXAMPLES = {
    "two_link": ROOT / "cyclic_arm" / "scenarios" / "two_link_paper.toml",
    "ur5": ROOT / "examples" / "scenarios" / "ur5_cycle.toml",
    "panda": ROOT / "examples" / "scenarios" / "panda_cycle.toml",
}

#: The child: runs check in-process, prints one JSON line on stderr's last line.
CHILD = r"""
import contextlib, io, json, resource, sys, time
from cyclic_arm.cli.app import main
import cyclic_arm
import cyclic_arm.cli.design as design
# plan.csv is written (--out) to compare the plans; its formatting is left out of the time
spent = [0.0]
plan_csv = design._plan_csv
def timed_plan_csv(rep):
    t = time.thread_time()
    out = plan_csv(rep)
    spent[0] += time.thread_time() - t
    return out
design._plan_csv = timed_plan_csv
buf = io.StringIO()
t0 = time.thread_time()
with contextlib.redirect_stdout(buf):
    code = main(["check", sys.argv[1], "--out", sys.argv[3]])
cpu = time.thread_time() - t0 - spent[0]
open(sys.argv[2], "w").write(buf.getvalue().replace(sys.argv[3], "OUT"))
use = resource.getrusage(resource.RUSAGE_SELF)
# VmHWM, not ru_maxrss: Linux carries the forking parent's peak into a child's ru_maxrss across exec
hwm = next(int(ln.split()[1]) * 1024 for ln in open("/proc/self/status") if ln.startswith("VmHWM:"))
print(json.dumps({"cpu": cpu, "proc": use.ru_utime + use.ru_stime, "rss": hwm, "code": code,
                  "package": cyclic_arm.__file__}), file=sys.stderr)
"""


def scenario(name: str, folder: Path) -> Path:
    """The scenario file of ``name``: an example's, or the one all_arms.py writes for the arm."""
    if name in EXAMPLES:
        return EXAMPLES[name]
    sys.path.insert(0, str(ROOT / "benchmarks"))
    import all_arms as aa
    import example_robot_data as erd
    import numpy as np

    from cyclic_arm.robot import load_robot

    locked = dict(aa.arms())[name]
    wrapper = erd.load(name)
    robot = load_robot(name, locked_joints=list(locked))
    home, amp, _ = aa.home_pose(robot, wrapper.model, wrapper.q0)
    draw = np.random.default_rng(aa.SEED).uniform(-1.0, 1.0, size=(3, robot.nv))
    sign = np.where(np.arange(robot.nv) % 2 == 0, 1.0, -1.0)
    text = aa.scenario_text(f'name = "{name}"', locked, home + draw * amp, np.minimum(aa.START, 0.25 * amp) * sign)
    path = folder / f"{name}.toml"
    path.write_text(text)
    return path


def run_once(path: Path, code_dir: Path | None, out: Path, timeout: float) -> dict:
    """One ``check`` in a fresh interpreter on the package in ``code_dir`` (None: the work tree)."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    env["PYTHONPATH"] = os.pathsep.join(str(p) for p in ([code_dir] if code_dir else []) + [ROOT])
    try:
        proc = subprocess.run(
            [sys.executable, "-c", CHILD, str(path), str(out), str(out.with_suffix(".d"))],
            env=env,
            capture_output=True,
            text=True,
            timeout=timeout,
            cwd=out.parent,  # not the source tree: `python -c` puts the working directory first on sys.path
        )
    except subprocess.TimeoutExpired:
        return {"timeout": timeout}
    last = proc.stderr.strip().splitlines()[-1] if proc.stderr.strip() else ""
    try:
        res = json.loads(last)
    except json.JSONDecodeError:
        return {"error": proc.stderr.strip()[-300:]}
    want = Path(code_dir or ROOT).resolve()
    if not Path(res["package"]).resolve().is_relative_to(want):
        raise SystemExit(f"the child imported {res['package']}, not the package under {want}")
    return res


def _fmt_cpu(runs: list[dict]) -> str:
    cpu = [r["cpu"] for r in runs if "cpu" in r]
    if not cpu:
        t = next((r["timeout"] for r in runs if "timeout" in r), None)
        return f"stopped after {t:.0f} s of wall time" if t is not None else "error"
    med = statistics.median(cpu)
    return f"{med:.2f}" + (f" [{min(cpu):.2f}–{max(cpu):.2f}]" if len(cpu) > 1 else "")


def _fmt_rss(runs: list[dict]) -> str:
    rss = [r["rss"] for r in runs if "rss" in r]
    return f"{max(rss) / 1024**3:.2f}" if rss else "—"


def _median(runs: list[dict], key: str = "cpu") -> float | None:
    cpu = [r[key] for r in runs if key in r]
    return statistics.median(cpu) if cpu else None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--models", nargs="+", default=MODELS, choices=MODELS)
    ap.add_argument("--before", type=Path, help="directory holding a copy of the old cyclic_arm package")
    ap.add_argument("--repeats", type=int, default=3, help="runs per model and version (one for tiago_dual)")
    ap.add_argument("--timeout", type=float, default=2400.0, help="wall-clock seconds before a run is stopped [s]")
    ap.add_argument("--json", type=Path, help="also write the rows here")
    args = ap.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for name in args.models:
            path = scenario(name, folder)
            reps = 1 if name in LONG else args.repeats
            runs: dict[str, list[dict]] = {"before": [], "after": []}
            texts: dict[str, str] = {}
            plans: dict[str, bytes] = {}
            versions = (["before"] if args.before else []) + ["after"]
            if reps == 1:  # the long ones: the work tree's first, so that a stopped old run loses nothing else
                versions.reverse()
            for i in range(reps):  # interleaved: the load of the machine falls on both alike
                for version in versions:
                    out = folder / f"{name}-{version}-{i}.txt"
                    res = run_once(path, args.before if version == "before" else None, out, args.timeout)
                    runs[version].append(res)
                    if out.exists():
                        texts.setdefault(version, out.read_text())
                    plan = out.with_suffix(".d") / "plan.csv"
                    if plan.exists():
                        plans.setdefault(version, plan.read_bytes())
                    print(name, version, res, file=sys.stderr, flush=True)
            same = None if "before" not in texts or "after" not in texts else texts["before"] == texts["after"]
            same_plan = None if "before" not in plans or "after" not in plans else plans["before"] == plans["after"]
            rows.append(
                {
                    "model": name,
                    "n": _joints(texts.get("after", "")),
                    "runs": runs,
                    "same_output": same,
                    "same_plan": same_plan,
                    "output": {v: texts.get(v) for v in versions},
                }
            )
            write(rows, args)  # after each model: a long run stopped midway keeps the rows so far


def _joints(text: str) -> int | None:
    """The joint count from check's table (its rows between the header rule and 'condition numbers')."""
    lines = text.splitlines()
    try:
        start = next(i for i, ln in enumerate(lines) if ln.startswith("-----")) + 1
        end = next(i for i, ln in enumerate(lines) if ln.startswith("condition numbers"))
    except StopIteration:
        return None
    return end - start


def _ratio(runs: list[dict], ref: list[dict]) -> str:
    """median(runs) / median(ref) [min–max over every pair of one run and one reference run]."""
    a, b = [r["cpu"] for r in runs if "cpu" in r], [r["cpu"] for r in ref if "cpu" in r]
    pairs = [x / y for x in a for y in b]
    text = f"{statistics.median(a) / statistics.median(b):.2f}"
    return text + (f" [{min(pairs):.2f}–{max(pairs):.2f}]" if len(pairs) > 1 else "")


def write(rows: list[dict], args: argparse.Namespace) -> None:
    """docs/generated/check_scaling.md from the rows."""
    ur5 = next((r for r in rows if r["model"] == "ur5"), None)
    head = [
        "# `cyclic-arm check`: time and memory against the number of joints",
        "",
        " ".join(
            [
                "Generated by `benchmarks/check_scaling.py`. Each cell is one `check` in a fresh interpreter",
                'with one BLAS thread: the thread CPU time of `main(["check", SCENARIO])` [s] (median [range]',
                "over the runs) and the process's peak resident memory (`VmHWM` of /proc/self/status) [GiB].",
                "*Before* is the package as committed before the ε scan on the polynomial cycle matrix and",
                "ARPACK and the analytic Jacobians of the corrected maps (a worktree of HEAD run from another",
                "directory), *after* the work tree, interleaved in the same run. *After / UR5 after*: the ratio",
                "of the medians [the smallest and largest ratio of one run of the model to one run of UR5].",
                "*Same plan*: the two versions wrote the same bytes of `plan.csv` (`--out`; its formatting is",
                "left out of the time). *Same output*: the two runs",
                "printed the same bytes on stdout (the report, ε and the manipulability); where not, the",
                "lines that differ are listed below the table. *Process CPU*: user",
                "and system time of the whole child process, interpreter start and imports included (what a",
                "user waits for at the command line). Scenarios: the example scenarios for the two-link arm,",
                "UR5 and the panda; `benchmarks/all_arms.py`'s for the example-robot-data arms",
                '(eps = "auto", law internal-state).',
            ]
        ),
        "",
        "| model | joints | before CPU [s] | after CPU [s] | before/after | after / UR5 after | "
        "after process CPU [s] (/ UR5's) | before peak [GiB] | after peak [GiB] | same plan | same output |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    lines = []
    u = _median(ur5["runs"]["after"]) if ur5 else None
    up = _median(ur5["runs"]["after"], "proc") if ur5 else None
    for r in rows:
        b, a = _median(r["runs"]["before"]), _median(r["runs"]["after"])
        speed = f"{b / a:.1f}×" if b and a else "—"
        rel = _ratio(r["runs"]["after"], ur5["runs"]["after"]) if a and u else "—"
        ap = _median(r["runs"]["after"], "proc")
        proc = f"{ap:.2f} ({ap / up:.2f})" if ap and up else "—"
        same = {None: "—", True: "yes", False: "NO"}[r["same_output"]]
        same_plan = {None: "—", True: "yes", False: "NO"}[r.get("same_plan")]
        lines.append(
            f"| {r['model']} | {r['n'] or '?'} | {_fmt_cpu(r['runs']['before']) if r['runs']['before'] else '—'} "
            f"| {_fmt_cpu(r['runs']['after'])} | {speed} | {rel} | {proc} | {_fmt_rss(r['runs']['before'])} "
            f"| {_fmt_rss(r['runs']['after'])} | {same_plan} | {same} |"
        )
    diffs = []
    for r in rows:
        before, after = (r.get("output") or {}).get("before"), (r.get("output") or {}).get("after")
        if before is None or after is None or before == after:
            continue
        diffs += [f"{r['model']}:", "", "```diff"]
        diffs += [
            ln
            for ln in difflib.unified_diff(before.splitlines(), after.splitlines(), "before", "after", n=0, lineterm="")
            if not ln.startswith("@@")
        ]
        diffs += ["```", ""]
    if diffs:
        lines += [
            "",
            " ".join(
                [
                    "Lines of stdout that differ between the versions. The corrected maps' Jacobians are analytic",
                    "now (RNEA's derivatives); before, central differences at a step of 1e-6 carried a rounding",
                    "error of up to about 1e-4 relative in the rows of ḣ(δ⁻), itself a difference over τ = 1e-4 s,",
                    "which moved ρ in its fifth or sixth digit. With a larger step the old differences tend to",
                    "the new numbers (two-link ρ(1e-3) = 0.61846, 0.618436, 0.618436, 0.618437 at steps 1e-6,",
                    "1e-5, 1e-4, 1e-3; now 0.618437). The chosen ε and the predicted limits are unchanged.",
                ]
            ),
            "",
            *diffs[:-1],
        ]
    atomic_write_bytes(OUT, ("\n".join(head + lines) + "\n").encode())
    print("\n".join(head + lines))
    if args.json:
        atomic_write_bytes(args.json, json.dumps(rows, indent=1).encode())


if __name__ == "__main__":
    main()
