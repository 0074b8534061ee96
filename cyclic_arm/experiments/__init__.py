"""Experiments that compose robot, inner loop, controller and simulation: Section 4's run."""

from .paper import PaperReport, format_paper, run_paper, write_paper

__all__ = ["PaperReport", "format_paper", "run_paper", "write_paper"]
