"""The run's progress bar reports the intervals of a long cycle, throttled, and changes no number.

Lines are counted against a fake clock, never timed: the expected counts follow from the
throttle's rule (a report once the cycle has lasted ``INTERVALS_AFTER`` seconds, then at most one
every ``INTERVAL_EVERY`` seconds, none for a cycle's last interval, whose cycle line follows).
"""

from __future__ import annotations

import io
import math
import re
import sys
import time
import types

import numpy as np
import pytest

import cyclic_arm as ca
from cyclic_arm.cli import commands
from cyclic_arm.cli.app import main

R = 12  # intervals of the long cycle
CYCLES = 2
_INTERVAL_LINE = re.compile(r"cycle (\d+): interval (\d+)/(\d+)")


def _points(r: int) -> list[list[float]]:
    """r points of the paper arm on a small circle around (0.5, -0.5) rad."""
    return [[0.5 + 0.1 * math.cos(2 * math.pi * j / r), -0.5 + 0.1 * math.sin(2 * math.pi * j / r)] for j in range(r)]


def _scenario(tmp_path, r: int = R, *, plant: str = "pinocchio") -> str:
    path = tmp_path / "long_cycle.toml"
    path.write_text(
        f"""[robot]
name = "two_link_paper"
[cycle]
points = {_points(r)!r}
durations = {[0.5] * r!r}
[controller]
eps = 1e-3
gain = 0.5
[simulation]
cycles = {CYCLES}
dt = 1e-3
initial_offset = [0.02, -0.02]
[plant]
engine = "{plant}"
"""
    )
    return str(path)


class _Clock:
    """Seconds that advance by ``step`` at every reading, from 0 [s]."""

    def __init__(self, step: float) -> None:
        self.step, self.now = step, 0.0

    def __call__(self) -> float:
        self.now += self.step
        return self.now


def _slow_clock(monkeypatch, step: float = 100.0) -> None:
    """Make every reading of the bar's clock 100 s later than the last: every cycle is "long".

    The stage lines (the work before and after the cycles, on the real clock) are held back by a
    threshold no test reaches, so only the bar's lines are counted, whatever the machine's load.
    """
    fake = types.SimpleNamespace(**{name: getattr(time, name) for name in dir(time) if not name.startswith("_")})
    fake.perf_counter = _Clock(step)
    # the bar reads its clock through its module's ``time`` (before this change it lived in commands)
    monkeypatch.setattr(commands, "time", fake, raising=False)
    progress = sys.modules.get("cyclic_arm.cli.progress")
    if progress is not None:
        monkeypatch.setattr(progress, "time", fake)
        monkeypatch.setattr(progress, "STAGES_AFTER", 1e9)


@pytest.mark.parametrize("plant", ["pinocchio", "pinocchio-ticks", "mujoco"])
def test_a_long_cycle_reports_its_intervals_on_every_plant(tmp_path, monkeypatch, capsys, plant):
    if plant == "mujoco":
        pytest.importorskip("mujoco")
    _slow_clock(monkeypatch)
    code = main(["run", _scenario(tmp_path, plant=plant)])
    err = capsys.readouterr().err
    assert code == 0, err
    seen = [tuple(int(x) for x in m.groups()) for m in _INTERVAL_LINE.finditer(err)]
    # off a terminal each report is a line; every interval but a cycle's last is reported, and the
    # first cycle is timed from its first interval's end (the work before it is not the cycle's)
    expected = [(h + 1, k + 1, R) for h in range(CYCLES) for k in range(R - 1) if (h, k) != (0, 0)]
    assert seen == expected, err
    assert len(err.splitlines()) == len(expected) + CYCLES  # and one line per cycle, as before


def test_a_short_run_prints_no_interval_line(tmp_path, monkeypatch, capsys):
    code = main(["run", _scenario(tmp_path, r=3)])
    err = capsys.readouterr().err
    assert code == 0, err
    assert not _INTERVAL_LINE.search(err)


def _feed(bar, times: list[float], r: int) -> None:
    """One cycle of r intervals whose ends come at ``times`` [s] on the bar's clock."""
    clock = iter(times)
    bar.clock = lambda: next(clock)
    for k in range(r):
        bar.interval(0, k, r)


@pytest.mark.parametrize(("tty", "every"), [(True, "INTERVAL_EVERY"), (False, "INTERVAL_EVERY_LOG")])
def test_interval_reports_are_throttled(tty, every):
    from cyclic_arm.cli import progress

    r, tick = 200, 0.25  # a 50 s cycle, an interval every 0.25 s (exact in binary)
    out = io.StringIO()
    bar = progress.RunProgress("arm", clock=lambda: 0.0, out=out, tty=tty)
    times = [tick * (j + 1) for j in range(r - 1)]  # the last interval reads no clock
    _feed(bar, times, r)
    after, period = progress.INTERVALS_AFTER, getattr(progress, every)
    # the cycle is timed from its first interval's end; reports at that + after, + after + period, ...
    # up to the last interval end but one, read from the rule
    expected = math.floor((times[-1] - times[0] - after) / period) + 1
    assert bar.interval_lines == expected
    written = out.getvalue()
    assert written.count("interval") == expected
    assert written.count("\n") == (0 if tty else expected)  # a terminal redraws one line
    assert expected >= 5


def test_a_cycle_shorter_than_the_threshold_reports_nothing():
    from cyclic_arm.cli import progress

    out = io.StringIO()
    bar = progress.RunProgress("arm", clock=lambda: 0.0, out=out, tty=False)
    r = 10
    step = progress.INTERVALS_AFTER / (r - 2)  # from the first interval's end to the last but one: the threshold
    _feed(bar, [step * j * 0.999 for j in range(r - 1)], r)
    assert bar.interval_lines == 0
    assert out.getvalue() == ""
    again = progress.RunProgress("arm", clock=lambda: 0.0, out=out, tty=False)
    _feed(again, [step * j for j in range(r - 1)], r)  # the last but one ends at the threshold itself
    assert again.interval_lines == 1


def test_a_cycle_line_restarts_the_threshold():
    from cyclic_arm.cli import progress

    out = io.StringIO()
    now = [0.0]
    bar = progress.RunProgress("arm", clock=lambda: now[0], out=out, tty=False)
    now[0] = 100.0
    bar(1, 3)  # cycle 1 ends at 100 s: its line is shown, cycle 2 starts
    assert out.getvalue().count("\n") == 1
    now[0] = 100.0 + progress.INTERVALS_AFTER / 2
    bar.interval(1, 0, 10)
    assert bar.interval_lines == 0  # cycle 2 has not lasted the threshold
    now[0] = 100.0 + progress.INTERVALS_AFTER
    bar.interval(1, 1, 10)
    assert bar.interval_lines == 1
    assert "1/3 cycles; cycle 2: interval 2/10" in out.getvalue()


def test_the_interval_hook_changes_no_number(two_link):
    """The same run with and without the hook: every array of the Results is identical."""
    from cyclic_arm.sim.core import interval_progress

    cycle = ca.Cycle(points=_points(R), durations=[0.5] * R)
    opts = ca.RunOptions(cycles=CYCLES, eps=1e-3, initial_offset=(0.02, -0.02))
    plain = ca.simulate(two_link, ca.CyclicController(cycle, gain=0.5), opts)
    calls: list[tuple[int, int, int]] = []
    with interval_progress(lambda h, k, r: calls.append((h, k, r))):
        hooked = ca.simulate(two_link, ca.CyclicController(cycle, gain=0.5), opts)
    assert calls == [(h, k, R) for h in range(CYCLES) for k in range(R)]
    for name in ("states", "torques", "controls"):
        np.testing.assert_array_equal(getattr(hooked, name), getattr(plain, name))
    assert hooked.steps == plain.steps


def test_the_work_before_and_after_the_cycles_is_named(tmp_path, monkeypatch, capsys):
    """The lifted form and checks before the first cycle and the analysis after the last: a stage names them."""
    from cyclic_arm.cli import progress

    _slow_clock(monkeypatch)
    monkeypatch.setattr(progress, "STAGES_AFTER", 0.0)  # no threshold: each stage is said as it starts
    code = main(["run", _scenario(tmp_path)])
    err = capsys.readouterr().err.splitlines()
    assert code == 0, err
    before = [i for i, line in enumerate(err) if "building the controller and checking the run" in line]
    after = [i for i, line in enumerate(err) if "after the last cycle" in line]
    bars = [i for i, line in enumerate(err) if " cycles" in line or "interval" in line]
    assert len(before) == 1 and len(after) == 1, err
    assert err[before[0]].startswith("long_cycle: ") and err[after[0]].startswith("long_cycle: ")
    # before every line of the bar, and after the last one; nothing is said while the bar moves
    assert before[0] < bars[0] and after[0] > bars[-1], err
    assert len(err) == len(bars) + 2, err


def test_a_stage_that_reports_itself_writes_no_line():
    from cyclic_arm.cli.stages import Stages

    out = io.StringIO()
    with Stages("arm", after=0.0, out=out) as st:
        st.stage("named")
        st.stage(None)
        st._write()  # what the thread does once a stage has lasted its period
        st.stage("named again")
    assert st.lines == 2
    assert out.getvalue().count("\n") == 2 and "named again" in out.getvalue()
