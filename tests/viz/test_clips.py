import numpy as np
import pytest

from cyclic_arm.errors import ConfigError
from cyclic_arm.viz.clips import cycle_clips, default_cycles, parse_show_cycles


def test_parse_show_cycles_sorts_and_deduplicates():
    assert parse_show_cycles("40, 1,10,1") == (1, 10, 40)


@pytest.mark.parametrize("text, match", [("", "comma-separated"), ("1,x", "not an integer"), ("0", "start at 1")])
@pytest.mark.hostile_api
def test_parse_show_cycles_refuses(text, match):
    with pytest.raises(ConfigError, match=match) as err:
        parse_show_cycles(text)
    assert err.value.field == "--show-cycles"


def test_default_cycles_first_and_last():
    assert default_cycles(40) == (1, 40)
    assert default_cycles(1) == (1,)
    with pytest.raises(ConfigError, match="no cycle"):
        default_cycles(0)


def test_clips_resample_the_recorded_trajectory(short_run, two_link_scenario):
    durs = two_link_scenario.cycle.durations
    period = float(np.sum(durs))
    clips = cycle_clips(short_run, (1, 3), fps=20.0)
    assert [c.cycle for c in clips] == [1, 3]
    tr = short_run.trajectory
    for c in clips:
        assert c.t[0] == 0.0 and c.t[-1] == pytest.approx(period)
        assert c.q.shape == (int(period * 20) + 1, 2)
        # at recorded sample times the frame equals the recorded sample
        t0 = (c.cycle - 1) * period
        i = int(np.argmin(np.abs(tr.t - (t0 + 1.5))))
        assert tr.t[i] - t0 == pytest.approx(1.5, abs=1e-9)
        j = int(np.argmin(np.abs(c.t - 1.5)))
        np.testing.assert_allclose(c.q[j], tr.q[i], rtol=0, atol=1e-12)
        # every sample of the cycle is kept for the trace: 3 s at 10 ms, plus the
        # previous cycle's last sample (the start point) after the first cycle
        assert c.samples.shape == (300 if c.cycle == 1 else 301, 2)


@pytest.mark.hostile_api
def test_clips_refuse_missing_cycle_and_trajectory(short_run, two_link_scenario):
    with pytest.raises(ConfigError, match="not among the 4 completed") as err:
        cycle_clips(short_run, (5,))
    assert err.value.field == "--show-cycles"
    from dataclasses import replace

    with pytest.raises(ConfigError, match="record=True"):
        cycle_clips(replace(short_run, trajectory=None))
    with pytest.raises(ConfigError, match="force must have shape"):
        cycle_clips(short_run, force=np.zeros(3))
    with pytest.raises(ConfigError, match="positive durations"):
        cycle_clips(replace(short_run, durations=np.array([1.0, 1.0])))
