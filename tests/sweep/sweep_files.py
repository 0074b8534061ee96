"""Small sweep files shared by the sweep tests (6 cycles of the two-link arm)."""

BASE = """
[robot]
name = "two_link_paper"
[cycle]
points = [[0.7853981633974483, -0.7853981633974483], [0.7853981633974483, 0.0], [0.0, 0.0]]
durations = [1.0, 1.0, 1.0]
[controller]
law = "paper"
[simulation]
cycles = 6
dt = 1e-3
initial_offset = [0.05, -0.05]
"""
TINY = BASE + '[sweep]\neps = [1e-3]\ngain = [0.5, 1.0]\nbasis = ["poly3", "min-energy"]\n'
