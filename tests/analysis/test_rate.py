import numpy as np
import pytest

from cyclic_arm.analysis.rate import FLOOR, error_rate


def test_geometric_sequence_gives_its_ratio():
    e = 0.3 * 0.6 ** np.arange(15)
    assert error_rate(e) == pytest.approx(0.6, rel=1e-12)


def test_window_stops_at_the_floor():
    e = np.concatenate([1e-3 * 0.5 ** np.arange(10), [1e-12, 3e-12, 1e-12]])
    assert error_rate(e) == pytest.approx(0.5, rel=1e-12)
    # equals the mean of the log-ratios over the window
    w = e[:10]
    assert error_rate(e) == pytest.approx(np.exp(np.mean(np.diff(np.log(w)))), rel=1e-12)


def test_degenerate_cases():
    assert np.isnan(error_rate([1e-3]))
    assert np.isnan(error_rate([FLOOR / 2, 1e-3]))
    assert error_rate([1.0, np.inf]) == np.inf
    assert error_rate([1.0, 2.0, 4.0]) == pytest.approx(2.0)
