"""``HighGainLoop(eps, n)`` checks n once, at the boundary: a count of joints, or a ConfigError naming ``n``."""

from __future__ import annotations

import numpy as np
import pytest

from cyclic_arm.errors import ConfigError
from cyclic_arm.inner.highgain import HighGainLoop


@pytest.mark.parametrize("n", [-1, 0, "2", 2.5, True, None, float("nan"), float("inf"), [2], np.bool_(True), -(10**6)])
@pytest.mark.hostile_api
def test_a_joint_count_that_is_not_a_positive_integer_is_refused(n):
    with pytest.raises(ConfigError) as err:
        HighGainLoop(1e-3, n)
    assert err.value.field == "n"


@pytest.mark.parametrize("n", [1, 2, 7, 2.0, np.int64(3)])
def test_a_positive_integer_is_taken(n):
    loop = HighGainLoop(1e-3, n)
    assert loop.n == int(n) and isinstance(loop.n, int) and loop.damping.shape == (int(n),)
