"""Smaller refusals through ``cyclic_arm.cli.main``: exit 2 and one line that says what is wrong.

- a scenario or sweep file that is a FIFO or a device is named for what it is (it said "does not exist");
- ``bases --bases ''`` names the flag (it printed an empty table and exited 0);
- a task-space position of 1e300 m is refused before the inverse kinematics, without the
  RuntimeWarnings of its overflowing iterations.
"""

from __future__ import annotations

import os
import socket
from pathlib import Path

import pytest
from problems import BASE, SCENARIOS, scenario_text

from cyclic_arm.cli.app import main


def _one_line(capsys) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def _special(tmp_path: Path, kind: str) -> str:
    path = tmp_path / f"special-{kind}.toml"
    if kind == "fifo":
        os.mkfifo(path)
    elif kind == "zero-link":
        path.symlink_to("/dev/zero")
    elif kind == "null-link":
        path.symlink_to("/dev/null")
    elif kind == "socket":
        sock = socket.socket(socket.AF_UNIX)
        sock.bind(str(path))
        sock.close()
    else:
        return kind  # a device path itself
    return str(path)


KINDS = {
    "fifo": "a FIFO",
    "zero-link": "a character device",
    "null-link": "a character device",
    "/dev/zero": "a character device",
    "/dev/null": "a character device",
    "socket": "a socket",
}


@pytest.mark.parametrize("command", ["run", "check", "bases", "region"])
@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.hostile_cli
def test_a_scenario_that_is_not_a_regular_file_is_named_for_what_it_is(tmp_path, capsys, command, kind):
    assert main([command, _special(tmp_path, kind)]) == 2
    line = _one_line(capsys)
    assert line.startswith("error: scenario: ") and f"is {KINDS[kind]}, not a regular file" in line, line
    assert "does not exist" not in line


@pytest.mark.parametrize("kind", ["fifo", "zero-link", "/dev/zero"])
@pytest.mark.hostile_cli
def test_a_sweep_file_that_is_not_a_regular_file_is_named_for_what_it_is(tmp_path, capsys, kind):
    assert main(["sweep", _special(tmp_path, kind), "--out", str(tmp_path / "out")]) == 2
    line = _one_line(capsys)
    assert f"is {KINDS[kind]}, not a regular file" in line, line


@pytest.mark.hostile_cli
def test_a_missing_scenario_still_says_it_does_not_exist(tmp_path, capsys):
    assert main(["run", str(tmp_path / "nope.toml")]) == 2
    assert "does not exist" in _one_line(capsys)


@pytest.mark.hostile_cli
def test_a_scenario_that_is_not_utf8_is_one_line(tmp_path, capsys):
    path = tmp_path / "latin.toml"
    path.write_bytes(scenario_text().encode() + b"# caf\xe9\n")
    assert main(["run", str(path)]) == 2
    assert "not UTF-8" in _one_line(capsys)


@pytest.mark.parametrize("names", ["", ",", " , ", ",,,", "   "])
@pytest.mark.hostile_cli
def test_bases_with_no_basis_is_refused_naming_the_flag(tmp_path, capsys, names):
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(cycles=2))
    assert main(["bases", str(path), "--bases", names, "--workers", "1"]) == 2
    line = _one_line(capsys)
    assert line.startswith("error: --bases: must name at least one basis"), line


UR5_TASK = """
[robot]
name = "ur5"
[cycle]
frame = "tool0"
positions = [[0.4, 0.2, 0.3], [0.3, -0.2, 0.45], [0.5, 0.0, 0.2]]
durations = [1.0, 1.0, 1.0]
[controller]
eps = 1e-3
[simulation]
cycles = 1
"""

FAR = {
    "x-1e300": "[1e300, -0.2, 0.45]",
    "y-1e300": "[0.3, 1e300, 0.45]",
    "z-minus-1e300": "[0.3, -0.2, -1e300]",
    "all-1e300": "[1e300, 1e300, 1e300]",
    "x-1e200": "[1e200, -0.2, 0.45]",
    "x-1e20": "[1e20, -0.2, 0.45]",
    "x-1e6": "[1e6, -0.2, 0.45]",
    "x-max-float": "[1.7976931348623157e308, -0.2, 0.45]",
}


@pytest.mark.parametrize("command", ["run", "check"])
@pytest.mark.parametrize("position", FAR.values(), ids=FAR.keys())
@pytest.mark.hostile_cli
def test_a_position_far_beyond_the_arms_reach_is_one_line_without_warnings(tmp_path, capsys, command, position):
    path = tmp_path / "far.toml"
    path.write_text(UR5_TASK.replace("[0.3, -0.2, 0.45]", position))
    assert main([command, str(path)]) == 2
    line = _one_line(capsys)  # one line: no RuntimeWarning before it
    assert line.startswith("error: cycle.positions[1]: ") and "reach of 'tool0'" in line, line


@pytest.mark.parametrize("coords", ["[1e300, 0.0]", "[0.6, 1e300]", "[-1e300, -1e300]", "[1e30, 0.0]"])
@pytest.mark.hostile_cli
def test_plane_coordinates_far_off_the_arms_reach_are_one_line_without_warnings(tmp_path, capsys, coords):
    text = (
        (SCENARIOS / "wall_two_link.toml")
        .read_text()
        .replace("[[0.3, 0.0], [0.6, 0.0], [0.45, 0.0]]", f"[[0.3, 0.0], {coords}, [0.45, 0.0]]")
    )
    path = tmp_path / "wall.toml"
    path.write_text(text)
    assert main(["run", str(path), "--cycles", "1"]) == 2
    line = _one_line(capsys)
    assert line.startswith("error: cycle.positions[1]: ") and "reach of 'tip'" in line, line


@pytest.mark.hostile_cli
def test_a_sweep_of_a_far_position_is_one_line(tmp_path, capsys):
    path = tmp_path / "sweep.toml"
    path.write_text(
        UR5_TASK.replace("[0.3, -0.2, 0.45]", "[1e300, -0.2, 0.45]")
        + '[sweep]\neps = [1e-3]\ngain = [0.5]\nbasis = ["poly3"]\n'
    )
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "1"]) == 2
    assert "reach of 'tool0'" in _one_line(capsys)


def test_the_sweep_base_still_runs(tmp_path, capsys):
    """A control: the sweep files of these tests are read as before."""
    path = tmp_path / "sweep.toml"
    sweep = '[sweep]\neps = [1e-3]\ngain = [0.5]\nbasis = ["poly3"]\n'
    path.write_text(BASE.replace("cycles = 6", "cycles = 1") + sweep)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out"), "--workers", "1"]) == 0
