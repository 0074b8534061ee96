"""The ``cyclic-arm`` command line.

app       the parser, the handler table and ``main``
commands  run, demo, paper, robots, laws, native
design    check, bases, region, sweep
view      the viewing flags (--viz, --html, --plots, ...) and what they draw
paths     the one check of the output paths
codes     the exit codes
"""

from .app import main

__all__ = ["main"]
