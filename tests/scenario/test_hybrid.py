"""Scenario files with a [constraint] table, and `cyclic-arm run` on them."""

import json

import numpy as np
import pytest
from problems import SCENARIOS

from cyclic_arm import ConfigError
from cyclic_arm.cli.app import main
from cyclic_arm.scenario import build, load_scenario, parse_scenario

EXAMPLES = SCENARIOS

BASE = """
[robot]
name = "two_link_paper"
[constraint]
kind = "plane"
frame = "tip"
normal = [-1.0, 0.0, 0.0]
offset = -0.6
{extra_constraint}
[cycle]
points = [[-0.983, 1.885], [-0.106, 1.231], [-0.558, 1.612]]
durations = [1.0, 1.0, 1.0]
{forces}
[simulation]
cycles = 1
"""


def _parse(extra_constraint="", forces="forces = [5.0, 10.0, 5.0]"):
    return parse_scenario(BASE.format(extra_constraint=extra_constraint, forces=forces))


def test_shipped_scenarios_parse():
    for name in ("wall_two_link", "wall_two_link_tilted", "panda_table"):
        sc = load_scenario(EXAMPLES / f"{name}.toml")
        assert sc.constraint is not None and sc.constraint.kind == "plane"
        assert len(sc.forces) == sc.cycle.r
    tilted = load_scenario(EXAMPLES / "wall_two_link_tilted.toml")
    n_model = np.array(tilted.constraint.model_geometry["normal"])
    np.testing.assert_allclose(np.degrees(np.arccos(-n_model[0])), 2.0, rtol=1e-9)


def test_build_uses_model_and_friction():
    sc = _parse('friction = 0.5\n[constraint.model]\nnormal = [-0.99, -0.1, 0.0]')
    b = build(sc)
    ctrl = b.controller
    assert b.plant.constraint is not ctrl.constraint  # the plant's true surface, the controller's model
    np.testing.assert_allclose(ctrl.constraint.offset, -0.6)  # inherited from the true plane
    assert b.plant.tangential.coefficient == 0.5
    np.testing.assert_allclose(ctrl.forces[:, 0], [5.0, 10.0, 5.0])


@pytest.mark.parametrize(
    ("extra", "forces", "field", "match"),
    [
        ("radius = 1.0", "forces = [5.0, 10.0, 5.0]", "constraint.radius", "not used"),
        ("colour = 1", "forces = [5.0, 10.0, 5.0]", "constraint.colour", "unknown key"),
        ("", "", "cycle.forces", "missing key"),
        ("", "forces = [5.0, 10.0]", "cycle.forces", "one entry per point"),
        ("", "forces = [5.0, 'a', 5.0]", "cycle.forces[1]", "number"),
        ("[constraint.model]\nspin = 2", "forces = [5.0, 10.0, 5.0]", "constraint.model.spin", "unknown key"),
        ("[constraint.model]\nnormal = [0.0, 0.0]", "forces = [5.0, 10.0, 5.0]", "constraint.model.normal",
         "3 entries"),
    ],
)
@pytest.mark.hostile_api
def test_constraint_table_errors(extra, forces, field, match):
    with pytest.raises(ConfigError, match=match) as exc:
        _parse(extra, forces)
    assert exc.value.field == field


@pytest.mark.hostile_api
def test_kind_and_forces_without_constraint():
    with pytest.raises(ConfigError, match="unknown kind") as exc:
        parse_scenario(BASE.format(extra_constraint="", forces="forces = [1, 2, 3]").replace('"plane"', '"torus"'))
    assert exc.value.field == "constraint.kind"
    text = BASE.format(extra_constraint="", forces="forces = [1.0, 2.0, 3.0]")
    no_constraint = "\n".join(line for line in text.splitlines()
                              if not line.startswith(("[constraint]", "kind", "frame", "normal", "offset")))
    with pytest.raises(ConfigError, match="only used with a \\[constraint\\]") as exc:
        parse_scenario(no_constraint)
    assert exc.value.field == "cycle.forces"


def test_cli_run_constrained(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["run", str(EXAMPLES / "wall_two_link.toml"), "--cycles", "1", "--out", str(out)])
    assert code == 0
    text = capsys.readouterr().out
    assert "tangent" in text and "force" in text and "max constraint violation" in text
    summ = json.loads((out / "summary.json").read_text())
    assert np.shape(summ["errors"]["tangent"]) == (1, 3) and np.shape(summ["errors"]["force"]) == (1, 3)
    assert set(summ["final"]) == {"tangent", "force"}
    assert summ["max_constraint_violation"] < 1e-9


@pytest.mark.hostile_cli
def test_cli_bad_constraint_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text(BASE.format(extra_constraint="", forces="forces = [5.0, 10.0, 5.0]").replace('"tip"', '"nose"'))
    assert main(["run", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "nose" in err[0] and "valid frames" in err[0]
    flat = tmp_path / "flat.toml"
    flat.write_text(BASE.format(extra_constraint="", forces="forces = [5.0, 10.0, 5.0]")
                    .replace("[-1.0, 0.0, 0.0]", "[0.0, 0.0, 1.0]").replace("-0.6", "0.0"))
    assert main(["run", str(flat)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "rank-deficient" in err[0]


@pytest.mark.parametrize("step", ["general", "shared-surface", pytest.param("native", marks=pytest.mark.native)])
def test_step_is_chosen_in_the_simulation_table(tmp_path, step):
    text = BASE.format(extra_constraint="", forces="forces = [5.0, 10.0, 5.0]") + f'step = "{step}"\n'
    assert build(parse_scenario(text)).options.step == step
    out = tmp_path / "out"
    path = tmp_path / "s.toml"
    path.write_text(text)
    assert main(["run", str(path), "--out", str(out)]) == 0
    assert json.loads((out / "summary.json").read_text())["step"] == step


@pytest.mark.parametrize(("step", "match"), [
    ('"python"', "unknown step 'python'; valid with a \\[constraint\\] table: auto, native, shared-surface, general"),
    ("1", "must be a non-empty string"),
])
@pytest.mark.hostile_api
def test_a_bad_step_is_refused_naming_the_field(step, match):
    text = BASE.format(extra_constraint="", forces="forces = [5.0, 10.0, 5.0]") + f"step = {step}\n"
    with pytest.raises(ConfigError, match=match) as exc:
        parse_scenario(text)
    assert exc.value.field == "simulation.step"


@pytest.mark.hostile_cli
def test_a_step_that_does_not_apply_exits_2_naming_the_field(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(BASE.format(extra_constraint="[constraint.model]\nnormal = [-0.99, -0.1, 0.0]",
                                forces="forces = [5.0, 10.0, 5.0]") + 'step = "native"\n')
    assert main(["run", str(path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: simulation.step: the native step needs")
