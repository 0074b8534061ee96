"""Section 4's experiment end to end (fewer cycles than the paper's 50) and `cyclic-arm paper`."""

import json

import numpy as np
import pytest

from cyclic_arm.cli.app import main
from cyclic_arm.studies import run_paper
from cyclic_arm.studies.paper import KD, paper_controller


@pytest.fixture(scope="module")
def quantised():
    return run_paper(20, compare=False)


@pytest.fixture(scope="module")
def ideal():
    return run_paper(30, ideal=True, compare=False)


def test_controller_is_the_papers():
    ctrl = paper_controller()
    assert ctrl.slow.blocks == ("position", "velocity", "reference")
    assert ctrl.law.use_start_state is False  # L_1 = 0 in (5a)
    np.testing.assert_allclose(ctrl.law.E[0], 0.5 * np.eye(6))
    np.testing.assert_allclose(ctrl.P[0], ctrl.P[1])
    np.testing.assert_allclose(ctrl.targets[0], [np.pi / 4, -np.pi / 4, 0, 0, np.pi / 4, -np.pi / 4])


@pytest.mark.slow
def test_quantised_experiment_converges(quantised):
    """Measured: Σ position² ≈ 1e-2 at cycle 1 and ≈ 5e-5 (max over points) at cycle 20."""
    pos = quantised.pd.errors.sq()["position"]
    assert not quantised.pd.results.diverged and pos.shape == (20, 3)
    assert pos[0].max() > 5e-3
    assert pos[-1].max() < 3e-4
    assert np.all(pos[-1] < pos[0] / 100)


@pytest.mark.slow
def test_ideal_experiment_reaches_equilibrium_at_the_points(ideal):
    """Measured at cycle 30: Σ position² ≈ 7e-7, |v(t_k)| ≈ 3e-3 rad/s, |f(t_k)| ≈ 1.4e-2 N m."""
    err = ideal.pd.errors
    assert err.sq()["position"][-1].max() < 5e-6
    assert np.abs(err.v[-1]).max() < 0.01
    assert np.abs(err.torque[-1]).max() < 0.05
    # the slow state the controller measured agrees with the robot: θ̂ = θ, r − θ = f-part / Kp
    states = ideal.pd.results.states
    np.testing.assert_allclose(states[..., :2] - ideal.pd.results.targets[None, :, :2], err.q_err, atol=1e-12)


@pytest.mark.slow
def test_end_torque_is_the_command_held_from_t_k(ideal):
    """f(t_k) = −Kd v(t_k) − Kp(θ̂(t_k) − r(t_k)) is the torque the simulator applies on the step after t_k."""
    res = ideal.pd.results
    rows = np.arange(1, res.cycles * 3) * 1000  # trajectory row of the step (t_k, t_k + dt], every t_k but the last
    tr = res.trajectory
    # they differ only by −Kd (v(t_k + dt) − v(t_k)): the step's damping is implicit
    applied = tr.tau[rows] + np.array(KD) * (tr.v[rows] - tr.v[rows - 1])
    np.testing.assert_allclose(applied, ideal.pd.errors.torque.reshape(-1, 2)[:-1], rtol=0, atol=1e-12)


def test_cli_paper_writes_figures_and_summary(tmp_path, capsys):
    code = main(["paper", "--cycles", "3", "--out", str(tmp_path)])
    assert code == 0
    for k in range(3, 9):
        assert (tmp_path / f"fig{k}.png").stat().st_size > 10_000
    summ = json.loads((tmp_path / "summary.json").read_text())
    for key in ("position", "velocity", "torque"):
        assert np.array(summ["sq_errors"][key]).shape == (3, 3)
    assert summ["generic"]["cycles"] == 3 and "checks" in summ
    out = capsys.readouterr().out
    assert "Section 2: high gain" in out and "check position_sq_below_1e-6" in out


@pytest.mark.hostile_cli
def test_cli_paper_rejects_bad_cycles(capsys):
    assert main(["paper", "--cycles", "0"]) == 2
    assert "--cycles" in capsys.readouterr().err


@pytest.mark.hostile_cli
def test_cli_paper_rejects_a_file_as_out(tmp_path, capsys):
    target = tmp_path / "file.txt"
    target.write_text("x")
    assert main(["paper", "--cycles", "1", "--out", str(target)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not a directory" in err


def test_cli_paper_interrupted_before_a_cycle(tmp_path, monkeypatch, capsys):
    """Ctrl-C during the first cycle: exit 130, one line, nothing half-written."""
    import pinocchio

    def interrupt(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(pinocchio, "aba", interrupt)  # the simulator's step
    assert main(["paper", "--cycles", "2", "--out", str(tmp_path / "out")]) == 130
    assert "no cycle completed" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()
