"""The exit codes of ``cyclic-arm``, in one place.

0    finished
2    bad input: one line on stderr, ``error: field: problem``, no traceback
3    diverged
4    infeasible plan (``check``)
5    a compiled kernel cannot be built here (``native``, or ``[simulation] step = "native"``)
6    a sweep lost runs with a worker (killed, out of memory) or with its Dask scheduler: its completed rows are kept
130  interrupted by SIGINT; 143 by SIGTERM (completed cycles are still written with ``--out``)
"""

from __future__ import annotations

import sys

__all__ = ["EXIT_BAD_INPUT", "EXIT_DIVERGED", "EXIT_INCOMPLETE", "EXIT_INFEASIBLE", "EXIT_NO_NATIVE", "EXIT_OK",
           "EXIT_SIGINT", "EXIT_SIGTERM", "bad_input"]

EXIT_OK = 0
EXIT_BAD_INPUT = 2
EXIT_DIVERGED = 3
EXIT_INFEASIBLE = 4
EXIT_NO_NATIVE = 5
EXIT_INCOMPLETE = 6
EXIT_SIGINT = 130
EXIT_SIGTERM = 143


def bad_input(message: str) -> int:
    """Write ``error: message`` on one line of stderr and return :data:`EXIT_BAD_INPUT`."""
    sys.stderr.write(f"error: {message}\n")
    return EXIT_BAD_INPUT
