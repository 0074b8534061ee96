"""Interrupts of ``cyclic-arm run --out``: what each one keeps.

- Ctrl-C in the cycles: the completed cycles are written, exit 130 (tests/cli/test_app.py).
- Ctrl-C (or running out of memory) while the recorded trajectory is assembled: the cycles
  are written without the trajectory, and stderr says so.
- Ctrl-C in the analysis after the run (the slow radius): the completed run is written,
  marked interrupted, and the summary says what was not computed.
- Ctrl-C or SIGTERM during the save, once or twice: the save is completed, then exit 130
  (143); the third one aborts the save, and one line says what was not written.
- The recording itself is capped at a quarter of the memory budget; the summary says where it stops.

The interrupts are real signals (``signal.raise_signal``) sent from inside the step they
interrupt, through the real CLI (:func:`main`), in this process; one test sends them to a
subprocess from outside, during a multi-second save.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from problems import scenario_text

from cyclic_arm.cli import commands
from cyclic_arm.cli.app import main
from cyclic_arm.control.cyclic import CyclicController
from cyclic_arm.errors import ConfigError
from cyclic_arm.results import Results
from cyclic_arm.sim.free import FreeArm

CYCLES = 4


def _scenario(tmp_path: Path, *, cycles: int = CYCLES, record: bool = False) -> str:
    text = scenario_text(cycles=cycles)
    if record:
        text = text.replace("[simulation]", "[simulation]\nrecord = true\nrecord_every = 1")
    path = tmp_path / "s.toml"
    path.write_text(text)
    return str(path)


def _temporaries(out: Path) -> list[str]:
    return sorted(p.name for p in out.glob(".*.tmp"))


def _interrupting_savez(monkeypatch, signals: list[int]) -> None:
    """Make the npz writer send ``signals`` to this process (one after the other) before it writes."""
    real = np.savez_compressed

    def savez(file, *args, **kwargs):
        for sig in signals:
            signal.raise_signal(sig)
        return real(file, *args, **kwargs)

    monkeypatch.setattr(np, "savez_compressed", savez)


def test_ctrl_c_during_the_save_completes_it_then_exits_130(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    _interrupting_savez(monkeypatch, [signal.SIGINT])
    assert main(["run", _scenario(tmp_path), "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert "interrupt: finishing the save into" in err
    assert "interrupted during the save, which was completed first" in err
    res = Results.load(out)
    assert res.cycles == CYCLES and not res.interrupted  # the run itself was complete
    assert _temporaries(out) == []


def test_ctrl_c_between_the_run_and_the_save_waits_for_the_save(tmp_path, monkeypatch, capsys):
    """A signal in the statements after the run, before the save's shield is up, is not lost."""
    out = tmp_path / "out"
    real = commands._report_shielded

    def late(res, path):
        signal.raise_signal(signal.SIGINT)  # lands before the shield is installed
        return real(res, path)

    monkeypatch.setattr(commands, "_report_shielded", late)
    assert main(["run", _scenario(tmp_path), "--out", str(out)]) == 130
    res = Results.load(out)
    assert res.cycles == CYCLES and not res.interrupted
    assert _temporaries(out) == []
    assert signal.SIGINT not in signal.pthread_sigmask(signal.SIG_BLOCK, [])  # nothing left blocked


def test_two_ctrl_c_during_the_save_still_complete_it(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    _interrupting_savez(monkeypatch, [signal.SIGINT, signal.SIGINT])
    assert main(["run", _scenario(tmp_path), "--out", str(out)]) == 130
    assert "interrupt 1 more time to abort it" in capsys.readouterr().err
    assert Results.load(out).cycles == CYCLES
    assert _temporaries(out) == []


def test_double_ctrl_c_in_the_run_then_in_the_save_keeps_the_completed_cycles(tmp_path, monkeypatch, capsys):
    """The first Ctrl-C stops the run after cycle 2, the second falls in the save of those 2 cycles."""
    real_progress = commands._Progress.__call__

    def progress(self, done, total):
        real_progress(self, done, total)
        if done == 2:
            signal.raise_signal(signal.SIGINT)

    monkeypatch.setattr(commands._Progress, "__call__", progress)
    _interrupting_savez(monkeypatch, [signal.SIGINT])
    out = tmp_path / "out"
    assert main(["run", _scenario(tmp_path, cycles=50), "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert "finishing the save" in err and "interrupted after 2 completed cycles" in err
    res = Results.load(out)
    assert res.cycles == 2 and res.interrupted and res.stop_reason == "interrupted"
    assert _temporaries(out) == []


def test_sigterm_during_the_save_completes_it_then_exits_143(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    _interrupting_savez(monkeypatch, [signal.SIGTERM])
    assert main(["run", _scenario(tmp_path), "--out", str(out)]) == 143
    assert "completed first" in capsys.readouterr().err
    assert Results.load(out).cycles == CYCLES
    assert (
        signal.getsignal(signal.SIGTERM) == signal.SIG_DFL
        and signal.getsignal(signal.SIGINT) == signal.default_int_handler
    )


def test_a_third_ctrl_c_aborts_the_save_and_says_what_was_not_written(tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    assert main(["run", _scenario(tmp_path, cycles=1), "--out", str(out)]) == 0  # the previous result
    capsys.readouterr()
    _interrupting_savez(monkeypatch, [signal.SIGINT] * 3)
    assert main(["run", _scenario(tmp_path), "--out", str(out)]) == 130
    lines = [line for line in capsys.readouterr().err.splitlines() if line.startswith("interrupted during the save")]
    assert len(lines) == 1, lines
    assert "of this run were not written" in lines[0] and "still holds the previous result" in lines[0]
    assert Results.load(out).cycles == 1  # the previous pair, untouched
    assert _temporaries(out) == []


def test_a_save_aborted_after_its_last_write_says_the_pair_was_written(tmp_path, monkeypatch, capsys):
    from cyclic_arm.io import StagedFile

    real = StagedFile.commit

    def commit_then_interrupt(self):
        written = real(self)
        if self.path.name == "summary.json":  # the save's last step
            for _ in range(3):
                signal.raise_signal(signal.SIGINT)
        return written

    monkeypatch.setattr(StagedFile, "commit", commit_then_interrupt)
    out = tmp_path / "out"
    assert main(["run", _scenario(tmp_path), "--out", str(out)]) == 130
    assert "interrupted at the end of the save: " in capsys.readouterr().err
    assert Results.load(out).cycles == CYCLES


def test_ctrl_c_in_the_analysis_after_the_run_writes_the_completed_run(tmp_path, monkeypatch, capsys):
    def interrupted(self):
        signal.raise_signal(signal.SIGINT)
        raise AssertionError("the interrupt was not delivered")

    monkeypatch.setattr(CyclicController, "slow_radius", interrupted)
    out = tmp_path / "out"
    assert main(["run", _scenario(tmp_path), "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert (
        f"interrupted after {CYCLES} completed cycles; the analysis after the simulation was interrupted "
        "(slow_radius not computed)" in err
    )
    res = Results.load(out)
    assert res.cycles == CYCLES and res.interrupted
    assert res.stop_reason == "interrupted after the simulation"
    summary = json.loads((out / "summary.json").read_text())
    assert "slow_radius" not in summary and summary["scenario"] == "s"  # the file name
    assert "slow_radius not computed" in summary["analysis_incomplete"]


def test_ctrl_c_in_the_analysis_after_an_interrupted_run_keeps_its_cycles(tmp_path, monkeypatch, capsys):
    real_progress = commands._Progress.__call__

    def progress(self, done, total):
        real_progress(self, done, total)
        if done == 3:
            signal.raise_signal(signal.SIGINT)

    def interrupted(self):
        signal.raise_signal(signal.SIGINT)
        raise AssertionError("the interrupt was not delivered")

    monkeypatch.setattr(commands._Progress, "__call__", progress)
    monkeypatch.setattr(CyclicController, "slow_radius", interrupted)
    out = tmp_path / "out"
    assert main(["run", _scenario(tmp_path, cycles=50), "--out", str(out)]) == 130
    res = Results.load(out)
    assert res.cycles == 3 and res.interrupted and res.stop_reason == "interrupted"


def test_ctrl_c_before_the_simulation_says_nothing_was_written(tmp_path, monkeypatch, capsys):
    def interrupted(*args, **kwargs):
        signal.raise_signal(signal.SIGINT)
        raise AssertionError("the interrupt was not delivered")

    monkeypatch.setattr(CyclicController, "__init__", interrupted)
    out = tmp_path / "out"
    assert main(["run", _scenario(tmp_path), "--out", str(out)]) == 130
    assert capsys.readouterr().err.strip().splitlines() == [
        "interrupted before the simulation started: no cycle to write"
    ]
    assert not (out / "summary.json").exists()


def test_ctrl_c_while_the_trajectory_is_assembled_keeps_the_cycles(tmp_path, monkeypatch, capsys):
    def interrupted(self, parts):
        signal.raise_signal(signal.SIGINT)
        raise AssertionError("the interrupt was not delivered")

    monkeypatch.setattr(FreeArm, "trajectory", interrupted)
    out = tmp_path / "out"
    assert main(["run", _scenario(tmp_path, record=True), "--out", str(out)]) == 130
    err = capsys.readouterr().err
    assert "warning: recorded trajectory not kept: interrupted while it was assembled" in err
    res = Results.load(out)
    assert res.cycles == CYCLES and res.interrupted and res.trajectory is None
    assert res.stop_reason == "interrupted while the trajectory was assembled"


def test_out_of_memory_while_the_trajectory_is_assembled_keeps_the_cycles(tmp_path, monkeypatch, capsys):
    def exhausted(self, parts):
        raise MemoryError

    monkeypatch.setattr(FreeArm, "trajectory", exhausted)
    out = tmp_path / "out"
    assert main(["run", _scenario(tmp_path, record=True), "--out", str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warning: recorded trajectory not kept: assembling its ")
    assert err[0].endswith("of samples ran out of memory")
    res = Results.load(out)
    assert res.cycles == CYCLES and not res.interrupted and res.trajectory is None


def test_out_of_memory_while_the_trajectory_is_saved_saves_the_cycles(tmp_path, monkeypatch, capsys):
    real = np.savez_compressed

    def savez(file, *args, **kwargs):
        if "traj_q" in kwargs:
            raise MemoryError
        return real(file, *args, **kwargs)

    monkeypatch.setattr(np, "savez_compressed", savez)
    out = tmp_path / "out"
    assert main(["run", _scenario(tmp_path, record=True), "--out", str(out)]) == 0
    assert "warning: recorded trajectory not written: saving it ran out of memory" in capsys.readouterr().err
    res = Results.load(out)
    assert res.cycles == CYCLES and res.trajectory is None
    assert _temporaries(out) == []


def test_the_recording_is_capped_at_a_quarter_of_the_memory_budget(tmp_path, monkeypatch, capsys):
    """6 cycles of 3000 samples of (t, q, q̇, f) [7 doubles] need 1.0 MB; a 1.4 MB budget caps them at 0.35 MB."""
    monkeypatch.setenv("CYCLIC_ARM_MAX_MEMORY", str(1_400_000))
    out = tmp_path / "out"
    assert main(["run", _scenario(tmp_path, cycles=6, record=True), "--out", str(out)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warning: recorded trajectory truncated at t = "), err
    res = Results.load(out)
    assert res.cycles == 6 and not res.interrupted
    traj = res.trajectory
    kept = sum(a.nbytes for a in (traj.t, traj.q, traj.v, traj.tau))
    assert 0 < kept <= 350_000
    assert traj.t.size < 6 * 3000
    stop = float(res.meta["trajectory_incomplete"].split("t = ")[1].split(" s")[0])
    assert traj.t[-1] == pytest.approx(stop, abs=1e-9)  # the samples end where the note says
    np.testing.assert_allclose(np.diff(traj.t), 1e-3, rtol=1e-6)  # no gap inside what was kept


def test_the_shield_is_a_no_op_outside_the_main_thread():
    from cyclic_arm.io import held_interrupts

    seen = {}

    def worker():
        with held_interrupts() as held:
            seen["handler"] = signal.getsignal(signal.SIGINT)
            seen["held"] = held.signals

    thread = threading.Thread(target=worker)
    thread.start()
    thread.join()
    assert seen == {"handler": signal.default_int_handler, "held": []}


def test_the_shield_leaves_an_ignored_signal_ignored():
    from cyclic_arm.io import held_interrupts

    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        with held_interrupts() as held:
            assert signal.getsignal(signal.SIGINT) == signal.SIG_IGN
            signal.raise_signal(signal.SIGINT)
        held.deliver()
        assert held.signals == []
    finally:
        signal.signal(signal.SIGINT, previous)


@pytest.mark.slow
def test_double_ctrl_c_of_a_subprocess_during_a_multi_second_save(tmp_path):
    """A real terminal's double Ctrl-C: one stops the recorded run, the next arrives while its trajectory is saved."""
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "cyclic_arm.cli",
            "run",
            _scenario(tmp_path, cycles=3000, record=True),
            "--out",
            str(out),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    stderr: list[str] = []
    reader = threading.Thread(target=lambda: stderr.extend(proc.stderr), daemon=True)
    reader.start()
    deadline = time.monotonic() + 60
    while not any("cycles" in line for line in stderr):  # the progress bar: the cycles are running
        assert proc.poll() is None and time.monotonic() < deadline, stderr
        time.sleep(0.05)
    time.sleep(1.0)
    os.kill(proc.pid, signal.SIGINT)
    for line in proc.stdout:  # the last line before the save
        if line.startswith("max joint-limit violation"):
            break
    os.kill(proc.pid, signal.SIGINT)
    proc.wait(timeout=120)
    reader.join(timeout=10)
    text = "".join(stderr)
    assert proc.returncode == 130, text
    assert "interrupt: finishing the save into" in text and "completed first" in text, text
    res = Results.load(out)
    assert 0 < res.cycles < 3000 and res.interrupted
    samples = 0 if res.trajectory is None else res.trajectory.t.size
    assert res.cycles * 3000 <= samples < (res.cycles + 1) * 3000, samples  # with the interrupted cycle's intervals
    assert _temporaries(out) == []
    # the second Ctrl-C did arrive during the save, not after it: only the save's shield says
    # "finishing the save" (the first interrupt stopped the cycles, outside the shield), and it says
    # it once, for one held signal
    held = [line for line in text.splitlines() if line.startswith("interrupt: finishing the save into")]
    assert len(held) == 1 and "interrupt 2 more times to abort it" in held[0], text


@pytest.mark.hostile_api
def test_load_refuses_an_npz_without_its_summary(tmp_path):
    """What a save interrupted between the npz and the summary leaves is refused, naming the path."""
    main(["run", _scenario(tmp_path, cycles=1), "--out", str(tmp_path / "out")])
    (tmp_path / "out" / "summary.json").unlink()
    with pytest.raises(ConfigError, match=str(tmp_path / "out")):
        Results.load(tmp_path / "out")
