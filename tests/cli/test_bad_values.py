"""Values that used to escape the checks as tracebacks: each gets exit 2 and one line naming the field."""

from __future__ import annotations

import subprocess
import sys

import pytest
from problems import TINY, WALL_JOINT_POINTS, scenario_text

from cyclic_arm.cli.app import main
from cyclic_arm.errors import ConfigError
from cyclic_arm.viz.server import LiveServer, check_port

BASE = scenario_text(cycles=1, disturbance=True)
LAW = 'basis = "poly3"'


def _law(law: str, key: str, value: str) -> tuple[str, str]:
    return LAW, f'{LAW}\nlaw = "{law}"\n[controller.options]\n{key} = {value}'


# (id, old text, new text, expected substring of the one stderr line)
CASES = [
    ("seed-negative", "[simulation]", "[sensors]\nseed = -1\n\n[simulation]", "sensors.seed"),
    ("seed-huge", "[simulation]", "[sensors]\nseed = 1e300\n\n[simulation]", "sensors.seed"),
    ("window-huge", "[simulation]", "[sensors]\nwindow = 1e308\n\n[simulation]", "sensors.window"),
    ("degree-huge", "[simulation]", "[sensors]\ndegree = 100000\n\n[simulation]", "sensors.degree"),
    ("cycles-1e308", "cycles = 1", "cycles = 1e308", "simulation.cycles"),
    ("rho-string", *_law("lifted-lqr", "rho", '"big"'), "controller.options.rho"),
    ("rho-huge", *_law("lifted-lqr", "rho", "1e308"), "controller.options.rho"),
    ("rho-tiny", *_law("lifted-lqr", "rho", "1e-300"), "controller.options.rho"),
    ("q-int-string", *_law("lifted-lqr", "q_int", '"big"'), "controller.options.q_int"),
    ("q-int-huge", *_law("lifted-lqr", "q_int", "1e308"), "controller.options.q_int"),
    ("scale-string", *_law("eps-corrected", "scale", '"big"'), "controller.options.scale"),
]


@pytest.mark.parametrize("case, old, new, match", CASES, ids=[c[0] for c in CASES])
@pytest.mark.hostile_cli
def test_cli_bad_value(tmp_path, capsys, case, old, new, match):
    assert old in BASE, case
    path = tmp_path / "s.toml"
    path.write_text(BASE.replace(old, new, 1))
    code = main(["run", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and err.startswith("error: ") and "Traceback" not in err
    assert match in err, err
    assert not (tmp_path / "out").exists()


@pytest.mark.hostile_cli
def test_cli_huge_plane_offset(tmp_path, capsys):
    path = tmp_path / "wall.toml"
    path.write_text(WALL_JOINT_POINTS.replace("offset = -0.6 ", "offset = 1e308 ").replace("cycles = 40", "cycles = 1"))
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "constraint.offset" in err and "Traceback" not in err, err


@pytest.mark.parametrize("address", ["ucx://127.0.0.1:8786", "tls://127.0.0.1:8786", "tcp://127.0.0.1:99999",
                                     "127.0.0.1:8786", "tcp://"])
@pytest.mark.hostile_cli
def test_cli_sweep_scheduler_protocol(tmp_path, capsys, address):
    path = tmp_path / "sweep.toml"
    path.write_text(TINY)
    code = main(["sweep", str(path), "--out", str(tmp_path / "o"), "--scheduler", address])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.splitlines()[-1].startswith("error: --scheduler:") and "Traceback" not in err, err


@pytest.mark.parametrize("port", [-5, 99999, 65536])
@pytest.mark.hostile_cli
def test_viewer_server_refuses_bad_port(port):
    proc = subprocess.run([sys.executable, "-m", "cyclic_arm.viz.server", "--port", str(port)],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "--port" in proc.stderr and "Traceback" not in proc.stderr
    with pytest.raises(ConfigError) as info:
        LiveServer(port=port)
    assert info.value.field == "--port"


@pytest.mark.hostile_api
def test_check_port():
    assert check_port(None) is None and check_port(0) == 0 and check_port(65535) == 65535
    for bad in (-1, 65536, True, "80", 1.5):
        with pytest.raises(ConfigError):
            check_port(bad)


def test_viewer_server_port_zero_reports_the_real_port():
    with LiveServer(port=0) as srv:
        port = int(srv.web_url.rsplit(":", 1)[1].split("/")[0])
        assert port > 0
