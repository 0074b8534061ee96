"""Design analysis on the slow solution and on Results (Section 2, end)."""
