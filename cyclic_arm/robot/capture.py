"""What C++ code writes straight to the process's stdout or stderr, captured around a call.

urdfdom prints its parse errors on fd 2 and Pinocchio its mesh-loading errors on fd 1, before
raising generic exceptions; the robot layer folds their text into one error or warning of its own.
"""

from __future__ import annotations

import os
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager

__all__ = ["native_output"]


@contextmanager
def native_output(fd: int, sink: list[str]) -> Iterator[None]:
    """Capture what is written on file descriptor ``fd`` (1 or 2) during the block, into ``sink``.

    The descriptor is restored however the block ends.
    """
    stream = sys.stdout if fd == 1 else sys.stderr
    stream.flush()
    saved = os.dup(fd)
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), fd)
        try:
            yield
        finally:
            stream.flush()
            os.dup2(saved, fd)
            os.close(saved)
            tmp.seek(0)
            sink.append(tmp.read().decode(errors="replace"))
