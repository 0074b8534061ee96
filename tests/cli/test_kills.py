"""SIGKILL of ``cyclic-arm run --out D`` at random moments: D loads as one run's pair or is refused.

Each directory first holds a previous run's pair (7 cycles); the CLI then runs a recorded
20-cycle scenario into it and is killed with SIGKILL at a uniform random moment of its life,
two at a time. Afterwards:

- :meth:`Results.load` returns a pair whose npz is the one the summary names (checked here
  independently: SHA-256 and run id), the previous run's or the new one's, or raises
  ConfigError naming the directory; nothing else;
- a temporary file a kill left is removed by the next save into the directory (the
  guarantee of :meth:`Results.save`: stale temporaries are cleaned under the directory's
  lock), after which the directory holds exactly the pair.

The killed processes are the CLI (``cyclic_arm.cli.main``, what ``python -m cyclic_arm.cli``
calls) forked from a server that has imported it once: a fresh interpreter spends about 1.5 s
importing before it touches D, so forking puts the kills where the writes are and keeps the
100 kills within a minute. A few kills of full ``python -m cyclic_arm.cli`` processes check
the same from the real entry point.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from problems import scenario_text

from cyclic_arm.errors import ConfigError
from cyclic_arm.results import Results

KILLS = 100
ENTRY_POINT_KILLS = 6
NEW_CYCLES, OLD_CYCLES, NEXT_CYCLES = 20, 7, 3

#: Reads one JSON request a line, {"argv", "log", "delay", "start"}; forks a child that runs the
#: CLI on argv with its output in log; SIGKILLs it ``delay`` seconds after its start (the fork,
#: or with start "save" the last line the CLI prints before its save) unless it ended (no kill
#: when delay is null); answers {"killed", "code", "life", "save"} on one line (save: from that
#: line to the end [s], or null).
SERVER = r"""
import json, os, signal, sys, time
from cyclic_arm.cli.app import main
import cyclic_arm.scenario, cyclic_arm.sim  # what the run handler imports lazily

MARK = b"max joint-limit violation"

for line in sys.stdin:
    req = json.loads(line)
    open(req["log"], "wb").close()  # there before the child writes, for the polls below
    t0 = time.monotonic()
    pid = os.fork()
    if pid == 0:
        fd = os.open(req["log"], os.O_WRONLY)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        sys.stdout.reconfigure(line_buffering=True)  # as PYTHONUNBUFFERED: the server sees the line at once
        try:
            code = main(req["argv"])
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        except BaseException:
            import traceback
            traceback.print_exc()
            code = 99
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    status, t_mark = None, None

    def poll():
        global status, t_mark
        done, st = os.waitpid(pid, os.WNOHANG)
        if done:
            status = st
        if t_mark is None and MARK in open(req["log"], "rb").read():
            t_mark = time.monotonic()

    while status is None and req["start"] == "save" and t_mark is None:
        poll()
        time.sleep(0.0005)
    if req["delay"] is not None and status is None:
        end = (t0 if req["start"] == "fork" else t_mark) + req["delay"]
        while status is None and time.monotonic() < end:
            poll()
            time.sleep(min(0.001, max(0.0, end - time.monotonic())))
        if status is None:
            os.kill(pid, signal.SIGKILL)
    while status is None:
        poll()
        time.sleep(0.0005)
    t1 = time.monotonic()
    killed = os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL
    code = os.WEXITSTATUS(status) if os.WIFEXITED(status) else -1
    print(json.dumps({"killed": killed, "code": code, "life": t1 - t0,
                      "save": None if t_mark is None else t1 - t_mark}), flush=True)
"""


def _results(cycles: int) -> Results:
    """A made-up 2-joint, 3-point run of ``cycles`` cycles (the previous pair, and the next save)."""
    rng = np.random.default_rng(cycles)
    return Results(
        robot="two_link_paper",
        nv=2,
        r=3,
        blocks=("position",),
        errors={"position": rng.random((cycles, 3))},
        states=rng.random((cycles, 3, 6)),
        targets=rng.random((3, 6)),
        torques=rng.random((cycles, 3, 2)),
        controls=rng.random((cycles, 3, 6)),
        durations=np.ones(3),
    )


class _Server:
    """One fork server (see :data:`SERVER`)."""

    def __init__(self) -> None:
        env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}  # nothing to fork but us
        self.proc = subprocess.Popen(
            [sys.executable, "-c", SERVER], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env
        )

    def run(self, argv: list[str], log: Path, delay: float | None, start: str = "fork") -> dict:
        self.proc.stdin.write(json.dumps({"argv": argv, "log": str(log), "delay": delay, "start": start}) + "\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        assert line, "the fork server died"
        return json.loads(line)

    def close(self) -> None:
        self.proc.stdin.close()
        self.proc.wait(timeout=30)


def _classify(out: Path) -> str:
    """``"old"`` or ``"new"`` for a pair that loads (checked independently of load), ``"refused"`` otherwise."""
    try:
        res = Results.load(out)
    except ConfigError as err:
        assert str(out) in str(err)
        return "refused"
    summary = json.loads((out / "summary.json").read_text())
    assert hashlib.sha256((out / "result.npz").read_bytes()).hexdigest() == summary["npz_sha256"]
    with np.load(out / "result.npz", allow_pickle=False) as z:
        assert str(z["run_id"]) == summary["run_id"]
    assert res.cycles == summary["cycles"] == len(summary["errors"]["position"])
    assert res.cycles in (OLD_CYCLES, NEW_CYCLES), res.cycles
    return "old" if res.cycles == OLD_CYCLES else "new"


def _after_the_kill(out: Path) -> dict:
    """What the kill left in ``out``, then the next save into it."""
    temps = sorted(p.name for p in out.glob(".*.tmp"))
    state = _classify(out)
    _results(NEXT_CYCLES).save(out)
    assert sorted(p.name for p in out.iterdir()) == ["result.npz", "summary.json"], list(out.iterdir())
    assert Results.load(out).cycles == NEXT_CYCLES
    return {"state": state, "temps": temps}


@pytest.fixture()
def scenario(tmp_path) -> Path:
    path = tmp_path / "s.toml"
    path.write_text(
        scenario_text(cycles=NEW_CYCLES).replace("[simulation]", "[simulation]\nrecord = true\nrecord_every = 10")
    )
    return path


@pytest.mark.slow
def test_sigkill_at_random_moments_leaves_one_runs_pair_or_a_refused_one(tmp_path, scenario):
    """Half the kills at a uniform moment of the child's life, half at a uniform moment of its save."""
    servers = [_Server(), _Server()]
    argv = ["run", str(scenario), "--out"]
    try:
        lives, saves = [], []

        def calibrate(i: int) -> None:  # unkilled runs on both servers at once, as the trials run
            out, log = tmp_path / f"calibration{i}", tmp_path / f"calibration{i}.log"
            for _ in range(3):
                rep = servers[i].run([*argv, str(out)], log, None, "save")
                assert rep["code"] == 0, log.read_text()
                lives.append(rep["life"])
                saves.append(rep["save"])
            assert Results.load(out).cycles == NEW_CYCLES

        with ThreadPoolExecutor(max_workers=2) as pool:
            list(pool.map(calibrate, range(2)))
        life, save = float(np.median(lives)), float(np.median(saves))
        rng = np.random.default_rng(20240607)
        plan = [
            ("fork", float(rng.uniform(0.0, life))) if i % 2 == 0 else ("save", float(rng.uniform(0.0, save)))
            for i in range(3 * KILLS)
        ]
        outcomes: list[dict] = []

        def trial(i: int) -> dict:
            out, log = tmp_path / f"run{i:03d}", tmp_path / f"run{i:03d}.log"
            _results(OLD_CYCLES).save(out)
            start, delay = plan[i]
            rep = servers[i % 2].run([*argv, str(out)], log, delay, start)
            if not rep["killed"]:
                assert rep["code"] == 0, log.read_text()
            return {**rep, "start": start, **_after_the_kill(out)}

        t0 = time.monotonic()
        i = 0
        with ThreadPoolExecutor(max_workers=2) as pool:
            # a run that ends before its delay is no kill: go on until 100 were
            while sum(o["killed"] for o in outcomes) < KILLS and i < 3 * KILLS:
                outcomes.extend(pool.map(trial, range(i, i + 2)))
                i += 2
        elapsed = time.monotonic() - t0
    finally:
        for server in servers:
            server.close()

    killed = [o for o in outcomes if o["killed"]]
    counts = {s: sum(o["state"] == s for o in killed) for s in ("old", "new", "refused")}
    in_save = sum(o["start"] == "save" for o in killed)
    print(
        f"\n{len(killed)} SIGKILLs in {len(outcomes)} runs ({in_save} during the save), {elapsed:.0f} s (a run "
        f"lives {life:.2f} s, its save {save:.3f} s): the previous pair loads {counts['old']}, the new "
        f"pair loads {counts['new']}, refused {counts['refused']}; a temporary file left by "
        f"{sum(bool(o['temps']) for o in killed)}, by none after the next save"
    )
    assert len(killed) >= KILLS
    assert counts["old"] + counts["new"] + counts["refused"] == len(killed)
    assert all(o["state"] == "new" for o in outcomes if not o["killed"])  # an unkilled run wrote its pair


@pytest.mark.slow
def test_sigkill_of_the_entry_point_process(tmp_path, scenario):
    """The same from ``python -m cyclic_arm.cli``, killed at uniform moments of its whole life."""
    t0 = time.monotonic()
    assert (
        subprocess.run(
            [sys.executable, "-m", "cyclic_arm.cli", "run", str(scenario), "--out", str(tmp_path / "calibration")],
            capture_output=True,
            timeout=120,
        ).returncode
        == 0
    )
    life = time.monotonic() - t0
    fractions = np.random.default_rng(7).uniform(0.5, 1.0, ENTRY_POINT_KILLS)  # past the imports, mostly

    def trial(i: int) -> dict:
        out = tmp_path / f"run{i}"
        _results(OLD_CYCLES).save(out)
        proc = subprocess.Popen(
            [sys.executable, "-m", "cyclic_arm.cli", "run", str(scenario), "--out", str(out)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        time.sleep(float(fractions[i]) * life)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=60)
        return {"killed": proc.returncode == -signal.SIGKILL, **_after_the_kill(out)}

    with ThreadPoolExecutor(max_workers=2) as pool:
        outcomes = list(pool.map(trial, range(ENTRY_POINT_KILLS)))  # each checked by _after_the_kill
    assert sum(o["killed"] for o in outcomes) >= ENTRY_POINT_KILLS // 2
    assert all(o["state"] == "new" for o in outcomes if not o["killed"])
