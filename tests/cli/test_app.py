import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from problems import SCENARIOS, scenario_text

from cyclic_arm.cli.app import main

EXAMPLES = SCENARIOS


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_run_writes_results(tmp_path, capsys):
    code = main(["run", write(tmp_path, scenario_text(cycles=5)), "--out", str(tmp_path / "out")])
    assert code == 0
    out = capsys.readouterr().out
    assert "position" in out and out.count("\n") > 5
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["cycles"] == 5 and summary["diverged"] is False
    assert len(summary["errors"]["position"]) == 5 and len(summary["errors"]["position"][0]) == 3


def test_diverging_run_exits_3(tmp_path, capsys):
    code = main(["run", write(tmp_path, scenario_text(eps=1e-2, cycles=40)), "--out", str(tmp_path / "out")])
    assert code == 3
    assert "diverged" in capsys.readouterr().err
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["diverged"] is True and 0 < summary["cycles"] < 40


BAD = [
    ("[robot", "malformed TOML"),
    (scenario_text().replace('"two_link_paper"', '"nosuchrobot"'), "robot.name: unknown robot"),
    (scenario_text().replace("[0.0, 0.0]]", "[0.0, 0.0, 0.0]]"), "cycle.points"),
    (scenario_text().replace("durations = [1.0, 1.0, 1.0]", "durations = [1.0, 0.0, 1.0]"), "cycle.durations"),
    (scenario_text().replace("[0.0, 0.0]]", "[0.0, 3.5]]"), "outside the joint limits"),
    (scenario_text().replace("gain = 0.5", "gain = 2.0"), "controller.gain"),
    (scenario_text().replace("basis = \"poly3\"", "basis = \"none\""), "controller.basis"),
]


@pytest.mark.parametrize("text, match", BAD)
@pytest.mark.hostile_cli
def test_bad_input_exits_2_with_one_line(tmp_path, capsys, text, match):
    code = main(["run", write(tmp_path, text)])
    assert code == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert match in err


@pytest.mark.hostile_cli
def test_singular_basis_exits_2(tmp_path, capsys, monkeypatch):
    import numpy as np

    import cyclic_arm.slow.basis as basis_mod

    singular = basis_mod.CallableBasis(lambda t, d: np.hstack([t * np.eye(2)] * 3), 2, 6, name="singular")
    monkeypatch.setitem(basis_mod.__dict__, "Poly3Basis", lambda m: singular)
    code = main(["run", write(tmp_path, scenario_text())])
    err = capsys.readouterr().err
    assert code == 2 and "condition number" in err and err.count("\n") == 1


@pytest.mark.hostile_cli
def test_missing_file_and_bad_arguments(tmp_path, capsys):
    assert main(["run", str(tmp_path / "none.toml")]) == 2
    assert "does not exist" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(["frobnicate"])
    assert exc.value.code == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_robots_and_laws(capsys):
    assert main(["robots"]) == 0
    out = capsys.readouterr().out
    assert "two_link_paper" in out and "ur5" in out
    assert main(["laws"]) == 0
    out = capsys.readouterr().out
    assert "paper" in out and "lifted-lqr" in out


@pytest.mark.native
def test_native_builds_the_kernels_and_names_them(capsys):
    assert main(["native"]) == 0
    name, path = capsys.readouterr().out.strip().split(": ")
    assert name == "steps" and Path(path).is_file()


def test_native_reports_a_failed_build_with_exit_5(tmp_path, capsys, monkeypatch):
    from cyclic_arm import native
    from cyclic_arm.errors import NativeBuildError

    failure = NativeBuildError("compiling steps.cpp failed (exit 1):\nerror: boom", field="native")
    monkeypatch.setitem(native._loaded, "steps", failure)
    assert main(["native"]) == 5
    assert "error: boom" in capsys.readouterr().err  # the compiler's output is shown here
    wall = (EXAMPLES / "wall_two_link.toml").read_text().replace("[simulation]", '[simulation]\nstep = "native"')
    assert main(["run", write(tmp_path, wall), "--cycles", "1"]) == 5
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: native: compiling steps.cpp failed")


def test_console_script_demo_subprocess(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "cyclic_arm.cli", "demo", "--cycles", "3", "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "final" in proc.stdout and "Traceback" not in proc.stderr


@pytest.mark.parametrize("sig, code", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupted_run_keeps_completed_cycles(tmp_path, sig, code):
    path = write(tmp_path, scenario_text(cycles=5000))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-m", "cyclic_arm.cli", "run", path, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(5.0)
    os.kill(proc.pid, sig)
    _, stderr = proc.communicate(timeout=60)
    assert proc.returncode == code, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["interrupted"] is True
    assert 0 < summary["cycles"] < 5000
    assert len(summary["errors"]["position"]) == summary["cycles"]
    assert (out / "result.npz").is_file() and not list(out.glob("*.tmp"))


@pytest.mark.parametrize("period, warned", [(2.0, True), (1.5, False), (3.0, False)])
def test_warning_for_a_disturbance_that_is_not_t_periodic(tmp_path, capsys, period, warned):
    text = scenario_text(cycles=1, disturbance=True)
    text = text.replace("offset = [0.0, 0.2]", f"offset = [0.0, 0.2]\nperiod = {period}")
    assert main(["run", write(tmp_path, text)]) == 0
    err = capsys.readouterr().err
    assert ("not T-periodic" in err) == warned
