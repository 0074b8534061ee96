"""A first step="auto" use builds the kernel in the background and leaves nothing behind at exit."""

import os
import subprocess
import sys
import textwrap
import time

import pytest

pytestmark = pytest.mark.native

#: A hang guard, never an assertion.
GUARD = 120.0

SCRIPT = textwrap.dedent("""
    import logging, os, time
    logging.basicConfig(level=logging.WARNING, format="%(message)s")
    from cyclic_arm import native
    first = native.auto_kernel("steps")
    print("first", first is None, native.building("steps"), flush=True)
    kids = set()
    for _ in range(200):  # until the compilers have started
        for task in os.listdir(f"/proc/{os.getpid()}/task"):
            with open(f"/proc/{os.getpid()}/task/{task}/children") as fh:
                kids |= {int(x) for x in fh.read().split()}
        if kids:
            break
        time.sleep(0.05)
    print("compilers", *sorted(kids), flush=True)
""")


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_a_first_auto_use_runs_the_python_step_and_exit_stops_the_build(tmp_path):
    env = {**os.environ, "CYCLIC_ARM_CACHE": str(tmp_path / "cache"), "CYCLIC_ARM_NATIVE": "1"}
    done = subprocess.run(
        [sys.executable, "-c", SCRIPT], env=env, capture_output=True, text=True, timeout=GUARD, check=False
    )
    assert done.returncode == 0, done.stderr
    out = dict(line.split(" ", 1) for line in done.stdout.splitlines())
    assert out["first"] == "True True"  # no module yet: None, and a build under way
    notes = [ln for ln in done.stderr.splitlines() if "background" in ln]
    assert len(notes) == 1 and "this run uses the Python step" in notes[0], done.stderr
    compilers = [int(p) for p in out["compilers"].split()]
    assert compilers  # the build had started its compilers when the process exited
    deadline = time.monotonic() + GUARD
    while any(_alive(p) for p in compilers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not [p for p in compilers if _alive(p)]
    folders = list((tmp_path / "cache" / "native").glob("steps-*"))
    left = [p.name for f in folders for p in f.iterdir() if p.name != ".lock"]
    assert left == [], left  # no module, no temporary, no objects' folder


def test_a_worker_or_wait_builds_in_the_foreground(monkeypatch):
    from cyclic_arm import native

    monkeypatch.setenv("CYCLIC_ARM_NATIVE", "wait")
    assert native._wait_wanted()
