"""``law_options`` is a mapping of option names; anything else is a ConfigError naming it (not a raw TypeError)."""

from __future__ import annotations

import numpy as np
import pytest
from problems import PAPER_POINTS

import cyclic_arm as ca
from cyclic_arm.errors import ConfigError

BAD = [[1], [("gain", 0.5)], "gain", 1, 0.5, True, {1: 0.5}, {("gain",): 0.5}, b"gain", (("gain", 0.5),)]


@pytest.mark.parametrize("options", BAD, ids=[repr(o) for o in BAD])
@pytest.mark.hostile_api
def test_law_options_that_are_not_a_mapping_of_names_are_refused(options):
    cycle = ca.Cycle(np.array(PAPER_POINTS), np.ones(3))
    with pytest.raises(ConfigError) as err:
        ca.CyclicController(cycle, law_options=options)
    assert err.value.field == "law_options"


def test_a_mapping_of_names_is_taken():
    cycle = ca.Cycle(np.array(PAPER_POINTS), np.ones(3))
    assert ca.CyclicController(cycle, law_options={"gain": 0.4}).gain == 0.4
    assert ca.CyclicController(cycle, law_options=None).gain == 0.5
