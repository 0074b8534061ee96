"""Studies driven by scenarios: Section 4's experiment, the comparison of bases, the region of convergence."""

from .paper import PaperReport, format_paper, run_paper, write_paper

__all__ = ["PaperReport", "format_paper", "run_paper", "write_paper"]
