"""Compile time of the native kernel from an empty cache: before and after, idle and under load.

"before" is ``cyclic_arm/native/steps.cpp`` of commit 653b089 (one translation unit that
instantiated Pinocchio's algorithms itself), compiled with the builder's one command; "after"
is today's kernel, built by :func:`cyclic_arm.native.build` into a fresh cache (its units in
parallel). The two alternate, first as the machine is, then with two ``yes > /dev/null``
loaders running (one per core of a 2-core machine). Wall time, the compilers' CPU time
(user + system of the child processes) and the load average are reported per build; the
"critical path" is the CPU time of the largest unit plus the link, which is the wall time of the
parallel build on an idle machine with one core per unit. The table goes to
``docs/generated/compile_time.md``.

    PYTHONPATH=$PWD python benchmarks/compile_time.py [--repeats 1]
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path

from cyclic_arm.io import atomic_write_bytes
from cyclic_arm.native import builder

ROOT = Path(__file__).resolve().parents[1]
SOURCE = ROOT / "cyclic_arm" / "native" / "steps.cpp"
BEFORE = "653b089"  # the last commit with the one-unit steps.cpp


def _children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def _timed(fn) -> tuple[float, float]:
    """(wall [s], CPU of the child processes [s]) of ``fn()``."""
    cpu0, t0 = _children_cpu(), time.perf_counter()
    fn()
    return time.perf_counter() - t0, _children_cpu() - cpu0


def build_before(work: Path) -> tuple[float, float]:
    """The one-unit kernel of commit BEFORE, compiled with the builder's one command."""
    text = subprocess.run(
        ["git", "-C", str(ROOT), "show", f"{BEFORE}:cyclic_arm/native/steps.cpp"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    src = work / "before" / "steps.cpp"
    src.parent.mkdir(parents=True)
    src.write_text(text)
    cmd = builder.toolchain().command(src, work / "before" / "_steps.so")
    return _timed(lambda: subprocess.run(cmd, check=True, capture_output=True))


def build_after(work: Path) -> tuple[float, float]:
    """Today's kernel into an empty cache, through the builder (units in parallel)."""
    root = work / "after"
    root.mkdir(mode=0o700)
    return _timed(lambda: builder.build(SOURCE, root=root, progress=False))


def critical_path(work: Path) -> tuple[float, dict[str, float]]:
    """CPU time of each unit compiled alone, and the largest plus the link [s]."""
    tools = builder.toolchain()
    per: dict[str, float] = {}
    objects = []
    for unit in builder.units(SOURCE):
        obj = work / f"{unit.name}.o"
        _, per[unit.name] = _timed(
            lambda u=unit, o=obj: subprocess.run(tools.compile_command(u, o), check=True, capture_output=True)
        )
        objects.append(obj)
    _, link = _timed(
        lambda: subprocess.run(tools.link_command(objects, work / "_steps.so"), check=True, capture_output=True)
    )
    per["link"] = link
    return max(v for k, v in per.items() if k != "link") + link, per


@contextmanager
def loaders(count: int):
    """``count`` processes of ``yes > /dev/null``, stopped on exit."""
    procs = [subprocess.Popen(["yes"], stdout=subprocess.DEVNULL) for _ in range(count)]
    try:
        yield
    finally:
        for p in procs:
            p.kill()
            p.wait()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--out", default=str(ROOT / "docs/generated/compile_time.md"))
    args = ap.parse_args()
    rows: dict[tuple[str, str], list[tuple[float, float, float]]] = {}
    with tempfile.TemporaryDirectory(prefix="compile_time-") as tmp:
        for r in range(args.repeats):
            for condition, extra in (("as found", 0), ("+2 yes loaders", 2)):
                with loaders(extra):
                    for name, fn in (("before (1 unit)", build_before), ("after (2 units, parallel)", build_after)):
                        work = Path(tmp) / f"{r}-{extra}-{name.split()[0]}"
                        work.mkdir()
                        load = os.getloadavg()[0]
                        wall, cpu = fn(work)
                        rows.setdefault((condition, name), []).append((wall, cpu, load))
                        print(
                            f"{condition:>15}  {name:<26} {wall:6.1f} s wall  {cpu:6.1f} s CPU  load {load:.1f}",
                            flush=True,
                        )
        path_cpu, per = critical_path(Path(tmp))
    compiler = builder.toolchain().fingerprint.split(chr(0))[0]
    lines = [
        "# Native kernel compile time, from an empty cache",
        "",
        f"`python benchmarks/compile_time.py --repeats {args.repeats}` on {platform.machine()}, "
        f"{os.cpu_count()} CPUs, Python {platform.python_version()}, {compiler}. "
        f'"before" is `steps.cpp` of commit {BEFORE} (one unit), "after" today\'s kernel through the builder. '
        "Medians over the repeats, [min, max] in brackets; CPU is the compilers' user + system time; "
        "load is the 1-minute load average when the build started (other jobs shared the machine).",
        "",
        "| condition | build | wall [s] | CPU [s] | load |",
        "|---|---|---|---|---|",
    ]

    def cell(values: list[float]) -> str:
        med = statistics.median(values)
        return f"{med:.1f}" if len(values) == 1 else f"{med:.1f} [{min(values):.1f}, {max(values):.1f}]"

    for (condition, name), got in rows.items():
        walls, cpus, loads = zip(*got, strict=True)
        lines.append(f"| {condition} | {name} | {cell(list(walls))} | {cell(list(cpus))} | {cell(list(loads))} |")
    before_cpu = statistics.median(c for (_, n), got in rows.items() if n.startswith("before") for _, c, _ in got)
    lines += [
        "",
        "CPU time of each unit of today's kernel compiled alone [s]: "
        + ", ".join(f"{k} {v:.1f}" for k, v in per.items())
        + f". Critical path (largest unit + link): **{path_cpu:.1f} s**, the wall time of the parallel build on "
        f"an idle 2-core machine; the one-unit build's idle wall time is its CPU time, {before_cpu:.1f} s "
        f"(median): {before_cpu / path_cpu:.1f}x.",
        "",
    ]
    atomic_write_bytes(Path(args.out), "\n".join(lines).encode())
    print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
