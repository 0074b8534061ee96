"""--plots: the PNGs are written and carry data."""

import warnings

import numpy as np
import pytest
from PIL import Image

import cyclic_arm as ca
from cyclic_arm.errors import ConfigError
from cyclic_arm.plots.run import write_run_plots
from cyclic_arm.scenario import build, load_scenario

C0 = np.array([0x1F, 0x77, 0xB4])  # matplotlib's first line colour (point 1 / joint 1)
C1 = np.array([0xFF, 0x7F, 0x0E])  # the second (point 2 / joint 2)


@pytest.fixture(scope="module")
def run():
    sc = load_scenario("two_link_paper")
    b = build(sc)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = ca.simulate(b.robot, b.controller, b.options.replace(cycles=6, record=True), disturbance=b.disturbance)
        return res, sc.cycle.durations


def _pixels_near(img, color, tol=40):
    return int((np.abs(img.astype(int) - color).max(axis=2) < tol).sum())


def test_run_plots_are_written_and_carry_data(tmp_path, run):
    res, _ = run
    paths = write_run_plots(res, tmp_path / "plots")
    names = sorted(p.name for p in paths)
    assert names == ["convergence_acceleration.png", "convergence_position.png", "convergence_velocity.png",
                     "last_cycle_q.png", "last_cycle_tau.png", "last_cycle_v.png"]
    for p in paths:
        assert p.stat().st_size > 15_000, p
        img = np.asarray(Image.open(p).convert("RGB"))
        assert img.shape[0] > 300 and img.shape[1] > 400
        # the curves of the first two points/joints are drawn (legend swatches alone are ~100 px)
        assert _pixels_near(img, C0) > 300, p
        assert _pixels_near(img, C1) > 300, p


def test_convergence_plot_is_semilog_with_one_line_per_point(tmp_path, run, monkeypatch):
    from matplotlib.figure import Figure

    res, durs = run
    seen = []
    savefig = Figure.savefig

    def keep(fig, *args, **kwargs):
        seen.append(fig)
        return savefig(fig, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", keep)
    write_run_plots(res, tmp_path)
    conv = seen[0].axes[0]
    assert conv.get_yscale() == "log"
    lines = [ln for ln in conv.get_lines() if ln.get_label().startswith("point")]
    assert len(lines) == res.r
    np.testing.assert_allclose(lines[1].get_ydata(), res.errors["position"][:, 1], rtol=1e-12)
    cycle = seen[3].axes[0]  # last_cycle_q: interval ends marked at δ1, δ1+δ2, T
    ends = sorted(ln.get_xdata()[0] for ln in cycle.get_lines() if ln.get_linestyle() == ":")
    np.testing.assert_allclose(ends, np.cumsum(durs))


@pytest.mark.hostile_api
def test_no_cycle_is_refused(tmp_path, run):
    from dataclasses import replace

    res, _ = run
    empty = replace(res, states=res.states[:0])
    with pytest.raises(ConfigError, match="no cycle"):
        write_run_plots(empty, tmp_path)


def test_cli_plots(tmp_path):
    from cyclic_arm.cli.app import main

    assert main(["demo", "--cycles", "3", "--plots", str(tmp_path / "p")]) == 0
    assert len(list((tmp_path / "p").glob("*.png"))) == 6
