"""``--plant`` on the command line decides which ``[plant]`` keys a scenario may set.

A scenario written for MuJoCo's contact (``friction``, ``solref``, ``force_law`` …) that does not
name the engine itself must run as ``cyclic-arm run S.toml --plant mujoco``: its keys are the
plant's the command line names, not the default plant's.
"""

from __future__ import annotations

import json

import pytest
from problems import SCENARIOS

from cyclic_arm.cli.app import main
from cyclic_arm.errors import ConfigError
from cyclic_arm.scenario import parse_scenario

pytest.importorskip("mujoco")

ENGINE = 'engine = "mujoco"\n'
MUJOCO_WALL = (SCENARIOS / "wall_two_link_mujoco.toml").read_text()


def without_engine() -> str:
    """The MuJoCo wall scenario with its [plant] keys but no engine (so, by itself, for our plant)."""
    assert ENGINE in MUJOCO_WALL and "friction = 0.0" in MUJOCO_WALL
    return MUJOCO_WALL.replace(ENGINE, "")


def test_the_scenario_alone_is_refused_for_the_default_plant():
    """The premise: without an engine, MuJoCo's contact keys are refused (our surface is rigid)."""
    with pytest.raises(ConfigError) as info:
        parse_scenario(without_engine())
    assert info.value.field == "plant"


def test_the_parser_checks_the_keys_against_the_plant_it_is_given():
    sc = parse_scenario(without_engine(), plant="mujoco")
    assert sc.plant == "mujoco" and sc.contact is not None and sc.contact["friction"] == 0.0


def test_run_with_plant_mujoco_runs_a_scenario_written_for_mujoco(tmp_path, capsys):
    path = tmp_path / "wall.toml"
    path.write_text(without_engine())
    out = tmp_path / "out"
    assert main(["run", str(path), "--plant", "mujoco", "--cycles", "1", "--out", str(out)]) == 0, (
        capsys.readouterr().err
    )
    assert json.loads((out / "summary.json").read_text())["plant"] == "mujoco"


@pytest.mark.hostile_cli
def test_the_command_line_plant_wins_over_the_scenario_engine(tmp_path, capsys):
    """The scenario names MuJoCo; ``--plant pinocchio`` refuses its MuJoCo keys, in one line naming the field."""
    path = tmp_path / "wall.toml"
    path.write_text(MUJOCO_WALL)
    assert main(["run", str(path), "--plant", "pinocchio", "--cycles", "1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: plant: [plant] ") and "pinocchio" in err[0], err
