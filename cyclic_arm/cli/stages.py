"""Progress lines on stderr for a command that works in stages with no output of its own.

``check`` and ``bases`` load a robot, resolve ``eps = "auto"``, plan and simulate before they
print their table: seconds to minutes on a large arm. Once a command has lasted
:data:`PROGRESS_AFTER` seconds, a line names the stage under way and the time so far, again
when the stage changes (at most one line a second: a stage that counts runs changes often)
and every :data:`PROGRESS_EVERY` seconds within a long stage. The lines
come from a daemon thread, so the work itself runs unchanged in the calling thread, and a
command that ends within the threshold prints nothing.
"""

from __future__ import annotations

import sys
import threading
import time
from typing import TextIO

__all__ = ["PROGRESS_AFTER", "PROGRESS_EVERY", "Stages"]

#: Seconds of silence after which a command says what it is doing [s].
PROGRESS_AFTER = 2.0
#: Seconds between two lines within one long stage [s].
PROGRESS_EVERY = 10.0


class Stages:
    """A context manager that reports the current stage of ``label`` on stderr once it is slow.

    Args:
        label: the command, e.g. ``"check ur5_cycle"``.
        after: seconds before the first line [s]; default :data:`PROGRESS_AFTER`.
        every: seconds between lines within a stage [s]; default :data:`PROGRESS_EVERY`.
        out: the stream; default ``sys.stderr`` (looked up when a line is written).
    """

    def __init__(
        self, label: str, *, after: float | None = None, every: float | None = None, out: TextIO | None = None
    ) -> None:
        self.label = label
        self.after = PROGRESS_AFTER if after is None else float(after)
        self.every = PROGRESS_EVERY if every is None else float(every)
        self.out = out
        self._stage: str | None = "starting"
        self._changed = True
        self._lock = threading.Lock()
        self._done = threading.Event()
        self._t0 = time.monotonic()
        self._last = -float("inf")
        self._thread: threading.Thread | None = None
        self.lines = 0

    def stage(self, text: str | None) -> None:
        """Name the stage that starts now (shown on the next line); None: a stage that reports itself.

        Within a stage of None (a run whose progress bar is moving) no line is written until the
        next named stage.
        """
        with self._lock:
            self._stage, self._changed = text, text is not None
        if self.after <= 0.0 and text is not None:  # no threshold: say it now, in order with the work
            self._write()

    def _write(self) -> None:
        with self._lock:
            if self._stage is None:  # the stage reports itself
                return
            now = time.monotonic()
            stage, self._changed, self._last = self._stage, False, now
            self.lines += 1
        stream = self.out if self.out is not None else sys.stderr
        stream.write(f"{self.label}: {stage} ({now - self._t0:.0f} s so far)\n")
        stream.flush()

    def _tick(self) -> None:
        while not self._done.wait(0.1):
            now = time.monotonic()
            if now - self._t0 < self.after:
                continue
            if (self._changed and now - self._last >= 1.0) or now - self._last >= self.every:
                self._write()

    def __enter__(self) -> Stages:
        self._t0 = time.monotonic()
        if self.after > 0.0:
            self._thread = threading.Thread(target=self._tick, name=f"stages-{self.label}", daemon=True)
            self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._done.set()
        if self._thread is not None:
            self._thread.join()
