"""Census of the hostile inputs in the tests, and how many of them fail on an older tree.

A hostile input is one test case (one parametrized case) carrying a marker of pyproject.toml:

- ``hostile_cli``: a hostile or bad input fed through the CLI (``cyclic_arm.cli.main`` or a
  subprocess) whose test asserts a clean refusal: exit 2 or the documented code, one line, no
  traceback (or, for a planted file the CLI must write past, the documented safe outcome);
- ``hostile_api``: a hostile input fed to the Python API whose test asserts the project's own
  exception class (``cyclic_arm.errors``) or a documented safe outcome (a watchdog trip, an
  escaped page, the old or the new pair after a full disk).

The cases are counted from ``pytest --collect-only -q -m <marker>``, per file. With ``--old DIR``
the same test files (this tree's tests) run with ``PYTHONPATH=DIR`` and ``PYTHONSAFEPATH=1``, so they exercise the code
of DIR (a ``git worktree`` of an older commit), one file at a time under a timeout; a case that
fails or errors there, or whose file cannot even be collected there (it imports what DIR does
not have), counts as failing on the old code. The table goes to docs/generated/hostile_inputs.md.

Usage::

    PYTHONPATH=. python benchmarks/hostile_inputs.py                      # counts only
    git worktree add /tmp/census_old 77dddd8
    PYTHONPATH=. nice -n 10 python benchmarks/hostile_inputs.py --old /tmp/census_old --raw /tmp/census.json
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import time
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "docs" / "generated" / "hostile_inputs.md"
MARKERS = ("hostile_cli", "hostile_api")
#: Seconds one test file may take on the old tree before the rest of its cases count as unfinished [s].
FILE_TIMEOUT = 900.0
_OUTCOME = re.compile(r"^(PASSED|FAILED|ERROR|XFAIL|XPASS) (.+)$")
_COLLECTION_ERROR = re.compile(r"^ERROR (\S+\.py)(?: - .*)?$")


def _pytest(
    args: list[str], *, env: dict[str, str] | None = None, timeout: float | None = None
) -> tuple[int | None, str]:
    """Run pytest from the repository root; (exit code or None on a timeout, stdout + stderr)."""
    cmd = [sys.executable, "-m", "pytest", "-p", "no:cacheprovider", *args]
    proc = subprocess.Popen(
        cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
    )
    try:
        out, _ = proc.communicate(timeout=timeout)
        return proc.returncode, out
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)  # the tests' own children go with it
        out, _ = proc.communicate()
        return None, out


def collect(marker: str) -> dict[str, list[str]]:
    """The node ids of the cases carrying ``marker`` in this tree, per test file."""
    code, out = _pytest(["--collect-only", "-q", "-m", marker])
    if code not in (0, 5):  # 5: nothing collected
        raise SystemExit(f"collection of -m {marker} failed (exit {code}):\n{out[-3000:]}")
    per_file: dict[str, list[str]] = defaultdict(list)
    for line in out.splitlines():
        if "::" in line and not line.startswith(("ERROR", "FAILED")):
            per_file[line.split("::", 1)[0]].append(line.strip())
    return dict(per_file)


@dataclass
class OldRun:
    """Outcomes of one test file's marked cases on the old tree."""

    failed: set[str] = field(default_factory=set)
    passed: set[str] = field(default_factory=set)
    note: str = ""
    seconds: float = 0.0
    imported: bool = True  # False: the file could not be collected on the old tree

    def to_json(self) -> dict:
        return {
            "failed": sorted(self.failed),
            "passed": sorted(self.passed),
            "note": self.note,
            "seconds": self.seconds,
            "imported": self.imported,
        }

    @classmethod
    def from_json(cls, d: dict) -> OldRun:
        return cls(set(d["failed"]), set(d["passed"]), d["note"], d["seconds"], d["imported"])


def run_old(path: str, ids: list[str], old: Path, timeout: float) -> OldRun:
    """Run the marked cases of test file ``path`` (this tree's) against the code of ``old``."""
    # PYTHONSAFEPATH: ``python -m pytest`` (and every ``python -m`` child of a test) would put the
    # working directory, this tree, ahead of PYTHONPATH on sys.path and test this tree's code instead
    env = {**os.environ, "PYTHONPATH": str(old), "PYTHONSAFEPATH": "1", "COLUMNS": "100000"}
    t0 = time.monotonic()
    code, out = _pytest(
        ["-q", "-rA", "-m", " or ".join(MARKERS), "-o", "console_output_style=classic", path], env=env, timeout=timeout
    )
    res = OldRun(seconds=time.monotonic() - t0)
    wanted = set(ids)
    for line in out.splitlines():
        m = _OUTCOME.match(line)
        # a case id may hold spaces and " - ", so the line is matched against the known ids
        node = (
            None if m is None else next((i for i in ids if m.group(2) == i or m.group(2).startswith(i + " - ")), None)
        )
        if node is not None:
            (res.passed if m.group(1) in ("PASSED", "XFAIL") else res.failed).add(node)
        elif _COLLECTION_ERROR.match(line):
            res.note, res.imported = "does not import on the old tree: every case counts as failing", False
    if res.note:
        res.failed = wanted - res.passed
    elif code is None:
        unfinished = wanted - res.passed - res.failed
        res.note = f"stopped after {timeout:.0f} s; {len(unfinished)} unfinished cases count as failing"
        res.failed |= unfinished
    else:
        skipped = wanted - res.passed - res.failed
        if skipped:
            res.note = f"{len(skipped)} skipped there (not counted as failing)"
    res.failed &= wanted
    res.passed &= wanted
    return res


def _commit(tree: Path) -> str:
    try:
        out = subprocess.run(
            ["git", "-C", str(tree), "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return str(tree)
    return out


def table(cases: dict[str, dict[str, list[str]]], old: dict[str, OldRun] | None, old_name: str | None) -> str:
    """The Markdown page: per-file counts, totals and, with an old tree, the cases failing there."""
    files = sorted({f for per in cases.values() for f in per})
    totals = {m: sum(len(v) for v in cases[m].values()) for m in MARKERS}
    lines = [
        "# Hostile inputs in the tests",
        "",
        "Written by `benchmarks/hostile_inputs.py`. A hostile input is one collected test case (each",
        "parametrized case counts once) marked `hostile_cli` (a bad input through the CLI, refused with exit 2",
        "or the documented code in one line, no traceback, or written past a planted file as documented) or",
        "`hostile_api` (a bad input to the Python API, refused with the project's own exception class or met",
        "with a documented safe outcome: a watchdog trip, an escaped page, the old or the new pair); see",
        "`[tool.pytest.ini_options] markers` in pyproject.toml. Counted with",
        "`pytest --collect-only -q -m hostile_cli` (and `hostile_api`). Not marked: signals, kills and",
        "interrupts (no input is hostile there), the positive controls beside the refusals (a value that must",
        "still load or run), and the native builder's toolchain failures.",
        "",
    ]
    if old is not None:

        def failing(m: str, *, imported: bool | None = None) -> int:
            return sum(
                len(old[f].failed & set(cases[m].get(f, [])))
                for f in files
                if f in old and (imported is None or old[f].imported == imported)
            )

        fails = {m: failing(m) for m in MARKERS}
        lines += [
            f"Old code: this tree's tests run against commit {old_name} (`PYTHONPATH=<worktree>`,",
            "`PYTHONSAFEPATH=1`, one file at a time). A case fails there if it fails or errors, or if its file",
            "does not import there (it imports a name the old code does not have): those are counted apart.",
            "",
            "| | cases | failed on the old code | of which failed a check | of which in a file that does not import |",
            "|---|---:|---:|---:|---:|",
        ]
        for m in MARKERS:
            lines.append(
                f"| `{m}` | {totals[m]} | {fails[m]} | {failing(m, imported=True)} | {failing(m, imported=False)} |"
            )
        lines += [
            "",
            "| test file | CLI cases | API cases | CLI failed on old | API failed on old | note |",
            "|---|---:|---:|---:|---:|---|",
        ]
        for f in files:
            c, a = cases["hostile_cli"].get(f, []), cases["hostile_api"].get(f, [])
            run = old.get(f, OldRun(note="not run"))
            fc, fa = len(run.failed & set(c)), len(run.failed & set(a))
            lines.append(f"| {f} | {len(c)} | {len(a)} | {fc} | {fa} | {run.note} |")
        lines.append(
            f"| **total** | **{totals['hostile_cli']}** | **{totals['hostile_api']}** | "
            f"**{fails['hostile_cli']}** | **{fails['hostile_api']}** | |"
        )
    else:
        lines += ["| | cases |", "|---|---:|"]
        for m in MARKERS:
            lines.append(f"| `{m}` | {totals[m]} |")
        lines += ["", "| test file | CLI cases | API cases |", "|---|---:|---:|"]
        for f in files:
            lines.append(f"| {f} | {len(cases['hostile_cli'].get(f, []))} | {len(cases['hostile_api'].get(f, []))} |")
        lines.append(f"| **total** | **{totals['hostile_cli']}** | **{totals['hostile_api']}** |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    from cyclic_arm.io import atomic_write_bytes

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", type=Path, help="a worktree of an older commit to run the marked cases against")
    parser.add_argument("--timeout", type=float, default=FILE_TIMEOUT, help="seconds per test file on the old tree")
    parser.add_argument("--only", nargs="*", default=None, help="run only these test files on the old tree")
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument(
        "--raw",
        type=Path,
        help="a JSON file of the old tree's outcomes: written after each file, and "
        "files already in it are not run again (a long census can be resumed)",
    )
    args = parser.parse_args(argv)
    cases = {m: collect(m) for m in MARKERS}
    for m in MARKERS:
        print(f"{m}: {sum(len(v) for v in cases[m].values())} cases in {len(cases[m])} files", flush=True)
    old: dict[str, OldRun] | None = None
    old_name = None
    if args.old is not None:
        old_name = _commit(args.old)
        old = {}
        files = sorted({f for per in cases.values() for f in per})
        if args.only:
            files = [f for f in files if f in set(args.only)]
        raw = json.loads(args.raw.read_text()) if args.raw is not None and args.raw.exists() else {}
        if raw and raw.get("old") != old_name:
            raise SystemExit(f"{args.raw} holds outcomes on {raw.get('old')}, not on {old_name}")
        done = {f: OldRun.from_json(d) for f, d in raw.get("files", {}).items()}
        for i, f in enumerate(files, 1):
            ids = cases["hostile_cli"].get(f, []) + cases["hostile_api"].get(f, [])
            same = f in done and set(raw["files"].get(f, {}).get("ids", ids)) == set(ids)  # no case added since
            run = done[f] if same else run_old(f, ids, args.old, args.timeout)
            old[f] = run
            if args.raw is not None:
                done[f] = run
                raw.setdefault("files", {})[f] = {**run.to_json(), "ids": ids}
                atomic_write_bytes(args.raw, json.dumps({"old": old_name, "files": raw["files"]}).encode())
            print(
                f"[{i}/{len(files)}] {f}: {len(run.failed)}/{len(ids)} fail on {old_name} ({run.seconds:.0f} s)"
                f"{'; ' + run.note if run.note else ''}",
                flush=True,
            )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_bytes(args.out, table(cases, old, old_name).encode())
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
