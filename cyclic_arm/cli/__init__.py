"""The ``cyclic-arm`` command line."""

from .app import main

__all__ = ["main"]
