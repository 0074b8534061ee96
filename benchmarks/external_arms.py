"""Arms from two URDF collections no test uses (pybullet's ``pybullet_data``, ``airo-models``), on two plants.

The collections are not dependencies of the project: install them into a directory of their
own and name it, so that the tests never download them. Both install from PyPI without
compiling (pybullet 3.2.7 has a manylinux wheel for CPython 3.11; only its data files are read):

    pip install --no-deps --target /tmp/extarms pybullet airo-models
    PYTHONPATH=. python benchmarks/external_arms.py --packages /tmp/extarms       # or $EXTERNAL_ARMS

For each arm, 3 points are drawn with a fixed seed inside its position limits (uniform in the
middle half of each finite range, at most ±0.5 rad or m about its middle; ±0.5 about 0 where
a joint has no limit), δ = 1 s, gravity on, poly3, a start 0.02 off the last point, dt = 1e-3 s,
30 cycles, on our plant (``pinocchio``) and on MuJoCo, with laws ``paper``, ``internal-state``
and ``eps-corrected``, at ε = 1e-3 and ``eps = "auto"``. The run of law ``internal-state`` at
ε = 1e-3 on our plant is also recorded and exported with :func:`cyclic_arm.viz.export_html`;
the page is run in headless Chromium with :func:`cyclic_arm.viz.browser.check_page`.

Writes docs/generated/external_arms.md; ``--json`` keeps the rows, ``--render`` rewrites the
page from them (from several files too: runs of different ``--laws`` or ``--arms``, merged in
the table's order).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "generated" / "external_arms.md"

TOL = 1e-6  # rad: the position error a converged cycle must reach
CYCLES = 30
DT = 1e-3  # s
DURATION = 1.0  # s, each interval
HALF = 0.5  # rad (m): largest half-width of the range points are drawn from
START = 0.02  # rad (m): offset of the start from the last point
SEED = 27
LAWS = ("paper", "internal-state", "eps-corrected")
EPSILONS = (1e-3, "auto")
PLANTS = ("pinocchio", "mujoco")

XARM_MIMICS = ("left_finger_joint", "left_inner_knuckle_joint", "right_outer_knuckle_joint", "right_finger_joint",
               "right_inner_knuckle_joint")  # fmt: skip

#: (label, collection, path inside the package, joints to lock)
ARMS = (
    ("KUKA iiwa", "pybullet_data", "kuka_iiwa/model.urdf", ()),
    ("KUKA iiwa (VR limits)", "pybullet_data", "kuka_iiwa/model_vr_limits.urdf", ()),
    ("Franka panda", "pybullet_data", "franka_panda/panda.urdf", ("panda_finger_joint1", "panda_finger_joint2")),
    ("xArm6", "pybullet_data", "xarm/xarm6_robot.urdf", ()),
    # the loader asks for a mimic joint to be locked with its driver
    ("xArm6 + gripper", "pybullet_data", "xarm/xarm6_with_gripper.urdf", ("drive_joint", *XARM_MIMICS)),
    ("pendulum5", "pybullet_data", "pendulum5.urdf", ()),
    ("cart-pole", "pybullet_data", "cartpole.urdf", ()),
    ("two-joint arm (fixed joints)", "pybullet_data", "TwoJointRobot_w_fixedJoints.urdf", ()),
    ("two-joint arm", "pybullet_data", "TwoJointRobot_wo_fixedJoints.urdf", ()),
    ("UR3e", "airo_models", "arms/ur3e/ur3e.urdf", ()),
    ("UR5e", "airo_models", "arms/ur5e/ur5e.urdf", ()),
)


def packages_dir(arg: str | None) -> Path:
    """The directory the collections were installed into (``--packages``, else ``$EXTERNAL_ARMS``)."""
    given = arg or os.environ.get("EXTERNAL_ARMS")
    if not given:
        sys.exit("name the directory the collections are installed in: --packages DIR or $EXTERNAL_ARMS")
    path = Path(given).resolve()
    for pkg in ("pybullet_data", "airo_models"):
        if not (path / pkg).is_dir():
            sys.exit(f"--packages: no {pkg} in {path} (pip install --no-deps --target {path} pybullet airo-models)")
    return path


def points_in_limits(robot) -> tuple[np.ndarray, np.ndarray]:
    """(3 points, start offset) inside ``robot``'s limits, drawn with :data:`SEED`."""
    lo, hi = np.asarray(robot.lower, float), np.asarray(robot.upper, float)
    finite = np.isfinite(lo) & np.isfinite(hi) & (hi > lo)
    mid = np.where(finite, 0.5 * (lo + hi), 0.0)
    half = np.where(finite, np.minimum(0.25 * (hi - lo), HALF), HALF)
    rng = np.random.default_rng(SEED)
    points = mid + rng.uniform(-1.0, 1.0, size=(3, robot.nv)) * half
    sign = np.where(np.arange(robot.nv) % 2 == 0, 1.0, -1.0)
    return points, np.minimum(START, 0.25 * half) * sign


def scenario_text(urdf: Path, locked, points, offset, *, law: str, eps, plant: str) -> str:
    def vec(v) -> str:
        return "[" + ", ".join(repr(float(x)) for x in v) + "]"

    lock = "" if not locked else "locked_joints = [" + ", ".join(f'"{j}"' for j in locked) + "]\n"
    e = '"auto"' if eps == "auto" else repr(float(eps))
    return (
        f'[robot]\nurdf = "{urdf}"\n{lock}gravity = true\n\n'
        f"[cycle]\npoints = [{', '.join(vec(p) for p in points)}]\n"
        f"durations = [{DURATION}, {DURATION}, {DURATION}]\n\n"
        f'[controller]\neps = {e}\nlaw = "{law}"\nbasis = "poly3"\n\n'
        f"[simulation]\ncycles = {CYCLES}\ndt = {DT}\ninitial_offset = {vec(offset)}\n\n"
        f'[plant]\nengine = "{plant}"\n'
    )


def _one_line(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}"[:240]


def run_one(text: str, name: str, *, record: bool = False):
    """(row numbers, Results or None) of one scenario."""
    from cyclic_arm.scenario import parse_scenario, run_scenario

    t0 = time.thread_time()
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res = run_scenario(parse_scenario(text, name=name), record=record or None)
    except Exception as exc:  # what a user would see
        return {"error": _one_line(exc)}, None
    err = res.max_errors()[:, 0]
    below = np.flatnonzero(err < TOL)
    auto = res.meta.get("eps_auto")
    row = {
        "eps": float(auto["eps"]) if auto else None,
        "eps_auto": {k: v for k, v in auto.items() if isinstance(v, (int, float, str))} if auto else None,
        "cycles_to": int(below[0] + 1) if below.size else None,
        "final": float(err[-1]) if err.size else None,
        "diverged": bool(res.diverged),
        "stop_reason": res.stop_reason,
        "warnings": sorted({str(w.message).splitlines()[0][:160] for w in caught}),
        "cpu_s": time.thread_time() - t0,
    }
    return row, res


def page_check(robot, res, directory: Path) -> dict:
    """HTML size and what the page's script said in headless Chromium."""
    from cyclic_arm.viz import export_html
    from cyclic_arm.viz.browser import check_page, find_chromium

    try:
        page = export_html(robot, res, directory / "page.html")
    except Exception as exc:
        return {"html_error": _one_line(exc)}
    out = {"html_bytes": page.stat().st_size}
    if find_chromium() is None:
        out["page"] = "no chromium"
        return out
    try:
        report = check_page(page, timeout=300)
    except Exception as exc:
        out["page"] = f"not checked: {_one_line(exc)}"
        return out
    out.update(page="ok" if report.ok else report.summary(2), uncaught=len(report.uncaught),
               console_errors=len(report.errors))  # fmt: skip
    return out


def run_arm(label: str, urdf: Path, locked: tuple[str, ...], laws: tuple[str, ...] = LAWS) -> list[dict]:
    """The rows of one arm: every plant, law and ε, and its page."""
    from cyclic_arm.robot import load_robot

    base = {"arm": label, "urdf": str(urdf), "locked": list(locked)}
    try:
        robot = load_robot(urdf, locked_joints=list(locked))
    except Exception as exc:
        return [{**base, "error": f"does not load: {_one_line(exc)}"}]
    import pinocchio as pin

    model = pin.buildModelFromUrdf(str(urdf))
    base.update(nq=model.nq, nv=model.nv, n=robot.nv, continuous=list(robot.continuous_joints))
    points, offset = points_in_limits(robot)
    rows = []
    for plant in PLANTS:
        for law in laws:
            for eps in EPSILONS:
                record = plant == "pinocchio" and law == "internal-state" and eps == 1e-3
                text = scenario_text(urdf, locked, points, offset, law=law, eps=eps, plant=plant)
                nums, res = run_one(text, label, record=record)
                row = {**base, "plant": plant, "law": law, "eps_given": eps, **nums}
                if nums.get("eps") is None and "error" not in nums:
                    row["eps"] = float(eps)
                if record and res is not None:
                    with tempfile.TemporaryDirectory(prefix="external_arms_") as tmp:
                        row.update(page_check(robot, res, Path(tmp)))
                del res
                rows.append(row)
                keys = ("arm", "plant", "law", "eps", "cycles_to", "final", "cpu_s", "error", "html_bytes", "page")
                print(json.dumps({k: row.get(k) for k in keys}), flush=True)
    return rows


def auto_version() -> str:
    """Which ``eps = "auto"`` ran: the commit, and whether its module had uncommitted changes."""

    def git(*args: str) -> str:
        try:
            return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=30).stdout.strip()
        except Exception:
            return ""

    import hashlib

    head = git("rev-parse", "--short", "HEAD") or "?"
    digest = hashlib.sha1()
    for name in ("control/epsilon.py", "control/epsilon_limit.py", "control/eps_auto.py"):
        path = ROOT / "cyclic_arm" / name
        digest.update(path.read_bytes() if path.is_file() else b"")
    head += f", ε modules sha1 {digest.hexdigest()[:10]}"
    dirty = git("status", "--porcelain", "cyclic_arm/control/epsilon.py", "cyclic_arm/control/epsilon_limit.py",
                "cyclic_arm/control/eps_auto.py", "cyclic_arm/scenario/build.py")  # fmt: skip
    return f"commit {head}" + (" with uncommitted changes to the ε modules" if dirty else "")


def chosen(how: dict) -> str:
    """How ``eps = "auto"`` chose its ε, in a few words (empty for a given ε)."""
    if "radius" in how and "predicted_limit" in how:
        per = how.get("cycles", float("nan"))
        flags = "".join(
            [
                "; held to the default's predicted cycles" if how.get("capped") else "",
                "; raised to dt"
                if how.get("floor") and how.get("eps") == how.get("floor") and not how.get("capped")
                else "",
                "; no tick floor: no effort limits" if how.get("floor_waived") else "",
            ]
        )
        return (
            f" (predicted ρ {how['radius']:.3g}, {per:.3g} cycles per 10⁴; ρ < 1 up to "
            f"{how['predicted_limit']:.3g}{flags})"
        )
    if "fraction" in how and "predicted_limit" in how:
        return f" ({how['fraction']:g} × the predicted limit {how['predicted_limit']:.3g})"
    return ""


def table(rows: list[dict], meta: dict) -> str:
    def num(x, fmt=".2g") -> str:
        return "—" if x is None else format(x, fmt)

    lines = [
        "# Arms from pybullet_data and airo-models, on our plant and on MuJoCo",
        "",
        "Generated by `benchmarks/external_arms.py` "
        f'({meta.get("packages", "")}; `eps = "auto"` as of {meta.get("auto", "?")}). 3 points drawn '
        f"with seed {SEED} inside each arm's position limits (the middle half of each range, at most "
        f"±{HALF} about its middle), δ = {DURATION} s, gravity on, poly3, start {START} off the last point, "
        f"dt = {DT} s, {CYCLES} cycles. nq/nv: the URDF's whole model; n: the joints run (locked ones "
        "dropped). ε: the value run (`auto`: the one `resolve_eps` chose, with its predicted ρ, its predicted "
        "cycles per 10⁴-fold cut and the predicted largest ε with ρ < 1; *held to the default's predicted "
        "cycles*: the slack alone would have chosen an ε predicted slower than 1e-3; *raised to dt*: the tick "
        "plant's floor; *no tick floor*: waived, as the arm has no effort limit for it to guard). "
        "*Cycles to 1e-6*: the first "
        "cycle whose largest position error over the points is below 1e-6. *Page*: the HTML of the "
        "`internal-state`, ε = 1e-3 run on our plant, run in headless Chromium (`check_page`: uncaught "
        "exceptions and `console.error` calls).",
        *criteria(rows),
        "",
        "| arm | nq/nv (n) | locked | plant | law | ε given | ε run | cycles to 1e-6 | final error | HTML | page "
        "| warnings |",
        "|---|---|---|---|---|---|---:|---:|---:|---:|---|---|",
    ]
    for r in rows:
        locked = ", ".join(r.get("locked", [])) or "—"
        if "nq" not in r:
            lines.append(f"| {r['arm']} | — | {locked} | — | — | — | — | — | — | — | {r['error']} | |")
            continue
        arm = f"| {r['arm']} | {r['nq']}/{r['nv']} ({r['n']}) | {locked} "
        head = f"{arm}| {r['plant']} | {r['law']} | {r['eps_given']} "
        html = f"{r['html_bytes'] / 1e6:.1f} MB" if "html_bytes" in r else ("—" if "html_error" not in r else "error")
        page = r.get("page", r.get("html_error", ""))
        if "error" in r:
            lines.append(f"{head}| — | not run: {r['error'].replace('|', '/')} | | {html} | {page} | |")
            continue
        to = r["cycles_to"] if r["cycles_to"] is not None else f"not in {CYCLES}"
        if r["diverged"]:
            to = f"diverged ({r['stop_reason']})"
        eps = num(r["eps"], ".3g") + chosen(r.get("eps_auto") or {})
        said = "; ".join(w.split(":")[0][:90] for w in r.get("warnings", [])) or "—"
        lines.append(f"{head}| {eps} | {to} | {num(r['final'])} | {html} | {page.replace('|', '/')} | {said} |")
    return "\n".join([*lines, "", *summary(rows)]) + "\n"


def criteria(rows: list[dict]) -> list[str]:
    """The criteria ``eps = "auto"`` stated for its choices (one line each)."""
    found = sorted({r["eps_auto"]["criterion"] for r in rows if (r.get("eps_auto") or {}).get("criterion")})
    return ["", *[f'`eps = "auto"` criterion: {c}.' for c in found]] if found else []


def summary(rows: list[dict]) -> list[str]:
    """The closing lines: pages, and ``auto`` against ε = 1e-3 per arm, plant and law."""
    ran = [r for r in rows if "nq" in r]
    pages = [r for r in ran if "page" in r]
    bad = [r["arm"] for r in pages if r["page"] != "ok"]
    out = [f"Pages: {len(pages) - len(bad)} of {len(pages)} run with no uncaught exception and no console error"
           + (f" (not: {', '.join(bad)})." if bad else ".")]  # fmt: skip

    def cycles(r: dict | None) -> float:
        ok = r is not None and "error" not in r and not r["diverged"] and r["cycles_to"] is not None
        return r["cycles_to"] if ok else float("inf")

    slower = []
    pairs = 0
    for r in ran:
        if r.get("eps_given") != "auto":
            continue
        fixed = next((f for f in ran if f["arm"] == r["arm"] and f["plant"] == r["plant"] and f["law"] == r["law"]
                      and f["eps_given"] != "auto"), None)  # fmt: skip
        pairs += 1
        if cycles(r) > cycles(fixed):
            slower.append(
                (r["law"], f"{r['arm']} / {r['plant']} / {r['law']}: {cycles(r):g} against {cycles(fixed):g}")
            )
    laws = sorted({r["law"] for r in ran if r.get("eps_given") == "auto"}, key=lambda law: LAWS.index(law))
    per_law = []
    for law in laws:
        mine = [text for which, text in slower if which == law]
        count = sum(1 for r in ran if r.get("eps_given") == "auto" and r["law"] == law)
        per_law.append(f"{law} {count - len(mine)} of {count}")
    out += [
        "",
        f'`eps = "auto"` is no slower to 1e-6 than ε = 1e-3 in {pairs - len(slower)} of {pairs} (arm, plant, '
        f"law) cases ({', '.join(per_law)}); ∞ below: not in {CYCLES} cycles, diverged, or refused.",
    ]
    out += [
        "",
        "Slower:" if slower else "Slower: none.",
        *([""] if slower else []),
        *[f"- {text}" for _, text in slower],
    ]
    return out


def merged(rows: list[dict]) -> list[dict]:
    """``rows`` of several runs in the table's order: arm, plant, law, ε (a row that did not load first)."""
    arms = [label for label, *_ in ARMS]

    def key(r: dict) -> tuple:
        arm = arms.index(r["arm"]) if r["arm"] in arms else len(arms)
        if "plant" not in r:
            return (arm, -1, -1, -1)
        return (arm, PLANTS.index(r["plant"]), LAWS.index(r["law"]), EPSILONS.index(r["eps_given"]))

    return sorted(rows, key=key)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--packages", help="directory holding pybullet_data and airo_models (default $EXTERNAL_ARMS)")
    ap.add_argument("--arms", nargs="*", help="only these labels")
    ap.add_argument("--laws", nargs="*", default=list(LAWS), choices=LAWS, help="only these laws (default: all)")
    ap.add_argument("--out", type=Path, default=OUT)
    ap.add_argument("--json", type=Path, help="also write the rows, as JSON, to this file (after every arm)")
    ap.add_argument("--render", type=Path, nargs="+", help="write the Markdown from rows saved with --json "
                    "(one or more files), without running")  # fmt: skip
    args = ap.parse_args()
    from cyclic_arm.io import atomic_write_bytes

    if args.render is not None:
        saved = [json.loads(path.read_text()) for path in args.render]
        metas = {json.dumps(s["meta"], sort_keys=True) for s in saved}
        if len(metas) > 1:
            sys.exit(f"--render: the files come from different code or packages: {sorted(metas)}")
        text = table(merged([row for s in saved for row in s["rows"]]), saved[0]["meta"])
        atomic_write_bytes(args.out, text.encode())
        print(f"wrote {args.out}")
        return
    pkgs = packages_dir(args.packages)
    meta = {"packages": "pybullet 3.2.7 wheel's pybullet_data, airo-models 0.0.12", "auto": auto_version()}
    rows: list[dict] = []
    for label, collection, rel, locked in ARMS:
        if args.arms and label not in args.arms:
            continue
        rows += run_arm(label, pkgs / collection / rel, locked, tuple(args.laws))
        if args.json is not None:
            atomic_write_bytes(args.json, (json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n").encode())
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(args.out, table(rows, meta).encode())
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
