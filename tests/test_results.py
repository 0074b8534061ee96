"""Results as a notebook shows them: the table and the plot carry the run's numbers, escaped."""

from __future__ import annotations

import re
from dataclasses import replace

import numpy as np
import pytest

import cyclic_arm as ca
from cyclic_arm import RunOptions, simulate


@pytest.fixture(scope="module")
def short(two_link):
    ctrl = ca.CyclicController(ca.Cycle([[0.785, -0.785], [0.785, 0.0], [0.0, 0.0]], [1.0, 1.0, 1.0]))
    return simulate(two_link, ctrl, RunOptions(cycles=4, initial_offset=[0.05, -0.05]))


def test_repr_html_tabulates_each_cycle_with_units(short):
    html = short._repr_html_()
    assert "<th>position [rad]</th>" in html and "<th>acceleration [rad/s²]</th>" in html
    rows = re.findall(r"<tr><td>(\d+)</td>(.*?)</tr>", html)
    assert [int(h) for h, _ in rows] == [1, 2, 3, 4]
    for (_, cells), expected in zip(rows, short.max_errors(), strict=True):
        values = [float(x) for x in re.findall(r"<td>([^<]+)</td>", cells)]
        np.testing.assert_allclose(values, expected, rtol=1e-3)
    polylines = re.findall(r'<polyline [^>]*points="([^"]+)"', html)
    assert len(polylines) == 3 and all(len(p.split()) == 4 for p in polylines)  # a line per block, a point per cycle


def test_repr_html_escapes_names(short):
    hostile = replace(short, robot="<script>alert(1)</script>", stop_reason="<b>x</b>")
    html = hostile._repr_html_()
    assert "<script>" not in html and "&lt;script&gt;" in html and "<b>x</b>" not in html


def test_units_reach_the_summary(short):
    assert short.summary()["units"] == {"position": "rad", "velocity": "rad/s", "acceleration": "rad/s²"}
    np.testing.assert_array_equal(short.durations, [1.0, 1.0, 1.0])
