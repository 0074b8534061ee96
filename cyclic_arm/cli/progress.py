"""The progress bar of ``run`` and ``paper`` on stderr: the cycles, and the intervals of a long cycle.

The bar appears once a run has lasted :data:`SHOW_AFTER` seconds and moves after each cycle. A
cycle of 100-200 points on a tick plant can take minutes, so within a cycle that has lasted
:data:`INTERVALS_AFTER` seconds the bar also says which interval the cycle has reached, at most
every :data:`INTERVAL_EVERY` seconds on a terminal (the line is redrawn in place) and every
:data:`INTERVAL_EVERY_LOG` seconds into a log or a pipe (one line each). The intervals come from
:func:`~cyclic_arm.sim.core.interval_progress`, which only observes the run: nothing it computes
depends on the bar. A run whose cycles are short prints the lines it printed before.

The work before the first cycle (the controller's lifted form, the checks) and after the last
(the slow loop's spectral radius of ``meta``) has no bar: on an arm of 100-200 points it takes
seconds to a minute. Inside :meth:`RunProgress.intervals` a :class:`~.stages.Stages` names it
once the run has lasted :data:`STAGES_AFTER` seconds, and is silent while the bar moves.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import TextIO

from .stages import Stages

__all__ = [
    "AFTER_THE_CYCLES",
    "BEFORE_THE_CYCLES",
    "INTERVALS_AFTER",
    "INTERVAL_EVERY",
    "INTERVAL_EVERY_LOG",
    "SHOW_AFTER",
    "STAGES_AFTER",
    "RunProgress",
]

#: Seconds a run lasts before its bar is shown [s].
SHOW_AFTER = 1.0
#: Seconds a cycle lasts before the bar names the interval it has reached [s].
INTERVALS_AFTER = 2.0
#: Seconds between two interval reports on a terminal [s].
INTERVAL_EVERY = 1.0
#: Seconds between two interval reports into a log or a pipe, where each is a line of its own [s].
INTERVAL_EVERY_LOG = 10.0

#: Seconds a run lasts before the work without a bar is named [s]: longer than the bar's threshold,
#: so that a run refused or finished within seconds prints the one line it printed before.
STAGES_AFTER = 5.0
#: The stage named until the first cycle or interval reports.
BEFORE_THE_CYCLES = "building the controller and checking the run"
#: The stage named after the last cycle, until the run returns.
AFTER_THE_CYCLES = "after the last cycle: the slow loop's analysis and the summary"

_WIDTH = 30  # characters of the bar


class RunProgress:
    """A progress bar on stderr, shown once a run has lasted more than :data:`SHOW_AFTER` seconds.

    Call it as ``progress(done, total)`` after each cycle (the ``progress`` of
    :class:`~cyclic_arm.sim.RunOptions`), and run the simulation inside :meth:`intervals` for the
    reports within a long cycle.

    Args:
        label: what runs, e.g. the scenario's name.
        clock: seconds from an arbitrary origin [s]; default :func:`time.perf_counter`.
        out: the stream; default ``sys.stderr`` (looked up when a line is written).
        tty: redraw one line in place; default: whether stderr is a terminal.

    Attributes:
        shown: a line has been written. interval_lines: interval reports written.
    """

    def __init__(
        self,
        label: str,
        *,
        clock: Callable[[], float] | None = None,
        out: TextIO | None = None,
        tty: bool | None = None,
    ) -> None:
        self.label = label
        self.clock = clock if clock is not None else time.perf_counter
        self.out = out
        self.tty = sys.stderr.isatty() if tty is None else bool(tty)
        self.t0 = self.clock()
        self.shown = False
        self.interval_lines = 0
        self.done, self.total = 0, 0
        # when the cycle under way started [s]; the first cycle's start is taken at its first interval's
        # end, so that the work before the cycles (the controller, the checks) is not counted in it
        self._cycle_t0: float | None = None
        self._last = -float("inf")  # when the last interval report was written [s]
        self._drawn = 0  # characters of the line drawn in place, to blank a longer one
        self._stages: Stages | None = None  # names the work without a bar, inside intervals()
        self._moving = False  # the bar has had a report: the stages are silent

    @property
    def _stream(self) -> TextIO:
        return self.out if self.out is not None else sys.stderr

    def _bar(self, fraction: float) -> str:
        fill = int(_WIDTH * min(max(fraction, 0.0), 1.0))
        return f"[{'#' * fill}{'.' * (_WIDTH - fill)}]"

    def _write(self, text: str, *, final: bool) -> None:
        stream = self._stream
        if self.tty:  # redraw in place, blanking what a longer line left
            pad = " " * max(0, self._drawn - len(text))
            self._drawn = 0 if final else len(text)
            stream.write(f"\r{text}{pad}{chr(10) if final else ''}")
        else:
            stream.write(f"{text}\n")
        stream.flush()
        self.shown = True

    def __call__(self, done: int, total: int) -> None:
        """Cycle ``done`` of ``total`` is complete."""
        now = self.clock()
        self.done, self.total, self._cycle_t0 = done, total, now
        if self._stages is not None and not self._moving:  # the bar moves: the stages fall silent
            self._stages.stage(None)
        self._moving = True
        shown = now - self.t0 >= SHOW_AFTER
        if shown and (self.tty or done == total or done % max(1, total // 10) == 0):
            line = f"{self.label} {self._bar(done / total)} {done}/{total} cycles"
            self._write(line, final=done == total or not self.tty)
        if self._stages is not None and done >= total:  # after the bar's last line
            self._stages.stage(AFTER_THE_CYCLES)

    def interval(self, h: int, k: int, r: int) -> None:
        """Interval k (0-based) of the r of cycle h (0-based) is complete: say so if the cycle is slow."""
        if not self._moving and self._stages is not None:
            self._stages.stage(None)
            self._moving = True
        if k + 1 >= r:  # the cycle's own line follows at once
            return
        now = self.clock()
        if self._cycle_t0 is None:
            self._cycle_t0 = now
            return
        if now - self._cycle_t0 < INTERVALS_AFTER:
            return
        if now - self._last < (INTERVAL_EVERY if self.tty else INTERVAL_EVERY_LOG):
            return
        self._last = now
        self.interval_lines += 1
        where = f"cycle {h + 1}: interval {k + 1}/{r}"
        if self.total:
            fraction = (self.done + (k + 1) / r) / self.total
            line = f"{self.label} {self._bar(fraction)} {self.done}/{self.total} cycles; {where}"
        else:  # no cycle is complete yet: the number of cycles is not known here
            line = f"{self.label}: {where}"
        self._write(line, final=False)

    @contextmanager
    def intervals(self) -> Iterator[RunProgress]:
        """Report the intervals of the runs inside the block (see :meth:`interval`), and name the work without a bar."""
        from ..sim.core import interval_progress

        with Stages(self.label, after=STAGES_AFTER, out=self.out) as stages, interval_progress(self.interval):
            self._stages, self._moving = stages, False
            stages.stage(BEFORE_THE_CYCLES)
            try:
                yield self
            finally:
                self._stages = None

    def close(self) -> None:
        """End the line drawn in place on a terminal."""
        if self.shown and self.tty:
            self._stream.write("\n")
            self._drawn = 0
