"""URDFs that used to crash the process or load as another robot: refused before Pinocchio sees them.

Generated here: kinematic loops and broken trees, chains too long for Pinocchio's parser (its
recursion overflows the stack at 5 000 links) or too many moving joints for its data (about
64·nv³ bytes), inertials that do not parse (urdfdom reads ``izz="abc"`` as a link without
mass), zero axes, and paths that are not files. Each is refused with one line naming the link,
joint or field, through the API (RobotModelError / RobotNotFound) and the CLI (exit 2).

The chains too long for Pinocchio run in a subprocess under a 3 GiB address-space limit: a
loader that let them through would kill the test process otherwise (SIGSEGV, or tens of GiB).
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from problems import scenario_text

import cyclic_arm as ca
from cyclic_arm.cli.app import main
from cyclic_arm.errors import CyclicArmError, RobotModelError
from cyclic_arm.robot.urdf_check import MAX_LINKS, MAX_MOVING_JOINTS


def _link(name: str, *, mass: str = "1.0", origin: str = 'xyz="0 0.1 0"', **inertia: str) -> str:
    values = {"ixx": "0.01", "ixy": "0", "ixz": "0", "iyy": "0.01", "iyz": "0", "izz": "0.01", **inertia}
    attrs = " ".join(f'{k}="{v}"' for k, v in values.items())
    return f'<link name="{name}"><inertial><origin {origin}/><mass value="{mass}"/><inertia {attrs}/></inertial></link>'


def _joint(name: str, parent: str, child: str, *, kind: str = "revolute", axis: str = "1 0 0") -> str:
    limit = '<limit lower="-3" upper="3" effort="50" velocity="5"/>' if kind != "fixed" else ""
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="0 0.2 0"/><axis xyz="{axis}"/>{limit}</joint>'
    )


def chain(n: int, *, fixed_after: int | None = None, bad_link: int = 1, **bad: str) -> str:
    """A URDF chain base -> l0 -> ... of ``n`` joints (revolute, fixed beyond ``fixed_after``).

    ``bad`` replaces link ``l<bad_link>``'s inertial values (``mass``, ``origin``, ``izz`` …).
    """
    parts = ['<robot name="chain">', '<link name="base"/>']
    for i in range(n):
        kind = "fixed" if fixed_after is not None and i >= fixed_after else "revolute"
        parts.append(_link(f"l{i}", **(bad if i == bad_link else {})))
        parts.append(_joint(f"j{i}", "base" if i == 0 else f"l{i - 1}", f"l{i}", kind=kind))
    return "\n".join([*parts, "</robot>"])


def _with(extra: str, base: str | None = None) -> str:
    return (base or chain(2)).replace("</robot>", extra + "</robot>")


#: (id, URDF text, what the one line must say): trees that are not one tree.
TREES = [
    ("loop-two-parents", _with(_joint("jx", "l1", "l0")), "child of two joints"),
    ("loop-back-to-base", _with(_joint("jx", "l1", "base")), "no root link"),
    ("loop-detached", _with(_link("a") + _link("b") + _joint("ja", "a", "b") + _joint("jb", "b", "a")), "loop"),
    ("loop-self", _with(_joint("jx", "l1", "l1")), "to itself"),
    ("loop-fixed", _with(_joint("jx", "l1", "l0", kind="fixed")), "child of two joints"),
    ("loop-three", _with(_link("a") + _joint("ja", "l1", "a") + _joint("jb", "a", "l0")), "child of two joints"),
    ("two-roots", _with(_link("island")), "2 root links"),
    ("missing-child", _with(_joint("jx", "l1", "nowhere")), "'nowhere'"),
    ("missing-parent", _with(_link("a") + _joint("jx", "nowhere", "a")), "'nowhere'"),
    ("duplicate-link", _with(_link("l1")), "link 'l1' is defined twice"),
    ("duplicate-joint", chain(2).replace('name="j1"', 'name="j0"'), "joint 'j0' is defined twice"),
    ("no-child-tag", _with('<joint name="jx" type="fixed"><parent link="l1"/></joint>'), "no <child"),
    ("no-links", '<robot name="x"></robot>', "no <link>"),
]

#: (id, inertial values of link l1, the attribute the line must name)
INERTIALS = [
    *[
        (f"{key}-{value}", {key: value}, key)
        for key in ("izz", "ixx", "iyy", "ixy", "ixz", "iyz")
        for value in ("abc", "inf", "1e400")
    ],
    *[(f"mass-{value}", {"mass": value}, "mass") for value in ("abc", "inf", "1e400", "nan", "-inf", "1_0", "")],
    ("mass-negative", {"mass": "-1"}, "negative"),
    ("mass-trailing-blank", {"mass": "2.5 "}, "mass"),
    ("izz-trailing-blank", {"izz": "0.01 "}, "izz"),
    ("izz-nan", {"izz": "nan"}, "izz"),
    ("izz-hex", {"izz": "0x1p-3"}, "izz"),
    ("origin-abc", {"origin": 'xyz="0 0 abc"'}, "xyz"),
    ("origin-inf", {"origin": 'xyz="0 inf 0"'}, "xyz"),
    ("origin-huge", {"origin": 'xyz="1e400 0 0"'}, "xyz"),
    ("origin-two-numbers", {"origin": 'xyz="0 0.1"'}, "xyz"),
    ("rpy-nan", {"origin": 'xyz="0 0.1 0" rpy="0 nan 0"'}, "rpy"),
    ("rpy-abc", {"origin": 'xyz="0 0.1 0" rpy="abc"'}, "rpy"),
]

#: (id, URDF text, what the one line must say): moving joints without a direction.
AXES = [
    ("axis-zero", chain(2).replace('axis xyz="1 0 0"', 'axis xyz="0 0 0"', 1), "j0"),
    ("axis-zero-second", 'axis xyz="0 0 0"'.join(chain(2).rsplit('axis xyz="1 0 0"', 1)), "j1"),
    ("axis-signed-zero", chain(2).replace('axis xyz="1 0 0"', 'axis xyz="-0 0.0 -0e3"', 1), "zero"),
]


def _write(tmp_path: Path, text: str, name: str = "arm.urdf") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _scenario(tmp_path: Path, urdf: Path) -> str:
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(cycles=1).replace('name = "two_link_paper"', f'urdf = "{urdf}"'))
    return str(path)


def _one_line_exit_2(capsys, argv: list[str]) -> str:
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert err.startswith("error: robot.urdf: "), err
    return err


def test_the_generated_chain_itself_loads(tmp_path):
    robot = ca.load_robot(_write(tmp_path, chain(2)))
    assert robot.nv == 2 and robot.model.inertias[2].mass == pytest.approx(1.0)


# ------------------------------------------------------------------ trees (API and CLI)
@pytest.mark.parametrize(("case", "text", "said"), TREES, ids=[c[0] for c in TREES])
@pytest.mark.hostile_api
def test_a_urdf_that_is_not_one_tree_is_refused(tmp_path, case, text, said):
    with pytest.raises(RobotModelError, match=r"^robot\.urdf: ") as info:
        ca.load_robot(_write(tmp_path, text))
    assert said in str(info.value)


@pytest.mark.parametrize(("case", "text", "said"), TREES, ids=[c[0] for c in TREES])
@pytest.mark.hostile_cli
def test_a_urdf_that_is_not_one_tree_is_one_line_on_the_cli(tmp_path, capsys, case, text, said):
    err = _one_line_exit_2(capsys, ["run", _scenario(tmp_path, _write(tmp_path, text))])
    assert said in err


# ------------------------------------------------------------------ sizes, in a subprocess
_PROBE = textwrap.dedent(
    """
    import resource, sys
    resource.setrlimit(resource.RLIMIT_AS, (3 * 1024**3, 3 * 1024**3))
    import cyclic_arm as ca
    from cyclic_arm.errors import RobotModelError
    try:
        ca.load_robot(sys.argv[1])
    except RobotModelError as exc:
        print("refused:", exc)
    else:
        print("loaded")
    """
)

#: (id, number of joints, revolute up to (None: all), what the line must say)
SIZES = [
    ("chain-999-moving", MAX_LINKS - 1, None, "joints that move"),
    ("chain-2000", 2000, None, "links"),
    ("chain-3000", 3000, None, "links"),
    ("chain-5000", 5000, None, "links"),
    ("chain-10000", 10000, None, "links"),
    ("chain-2000-fixed", 2000, 2, "links"),
    ("moving-one-too-many", MAX_MOVING_JOINTS + 1, None, f"more than {MAX_MOVING_JOINTS}"),
    ("links-one-too-many", MAX_LINKS, 2, f"more than the {MAX_LINKS}"),
]


def _probe(args: list[str]) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONFAULTHANDLER": ""}
    return subprocess.run(args, capture_output=True, text=True, timeout=300, env=env, check=False)


@pytest.mark.parametrize(("case", "n", "moving", "said"), SIZES, ids=[c[0] for c in SIZES])
@pytest.mark.hostile_api
def test_a_urdf_too_large_for_pinocchio_is_refused_before_it(tmp_path, case, n, moving, said):
    urdf = _write(tmp_path, chain(n, fixed_after=moving))
    proc = _probe([sys.executable, "-c", _PROBE, str(urdf)])
    assert proc.returncode == 0, f"exit {proc.returncode}: {proc.stderr[-400:]}"
    assert proc.stdout.startswith("refused: robot.urdf: ") and said in proc.stdout, proc.stdout


@pytest.mark.parametrize(("case", "n", "moving", "said"), SIZES[:5], ids=[c[0] for c in SIZES[:5]])
@pytest.mark.hostile_cli
def test_a_urdf_too_large_for_pinocchio_is_one_line_on_the_cli(tmp_path, case, n, moving, said):
    urdf = _write(tmp_path, chain(n, fixed_after=moving))
    code = "import resource, sys\nresource.setrlimit(resource.RLIMIT_AS, (3 * 1024**3,) * 2)\n"
    code += "from cyclic_arm.cli.app import main\nsys.exit(main(sys.argv[1:]))"
    proc = _probe([sys.executable, "-c", code, "run", _scenario(tmp_path, urdf)])
    assert proc.returncode == 2, f"exit {proc.returncode}: {proc.stderr[-400:]}"
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("error: robot.urdf: "), proc.stderr
    assert said in proc.stderr


def test_the_largest_accepted_arm_loads(tmp_path):
    robot = ca.load_robot(_write(tmp_path, chain(MAX_MOVING_JOINTS // 4, fixed_after=None)))
    assert robot.nv == MAX_MOVING_JOINTS // 4
    robot = ca.load_robot(_write(tmp_path, chain(MAX_LINKS - 1, fixed_after=2), "fixed.urdf"))
    assert robot.nv == 2


# ------------------------------------------------------------------ inertials
@pytest.mark.parametrize(("case", "bad", "key"), INERTIALS, ids=[c[0] for c in INERTIALS])
@pytest.mark.hostile_api
def test_an_inertial_that_does_not_parse_is_refused_with_its_link(tmp_path, case, bad, key):
    with pytest.raises(RobotModelError, match=r"^robot\.urdf: ") as info:
        ca.load_robot(_write(tmp_path, chain(2, **bad)))
    text = str(info.value)
    assert "link 'l1'" in text and key in text, text


@pytest.mark.parametrize(("case", "bad", "key"), INERTIALS[::3], ids=[c[0] for c in INERTIALS[::3]])
@pytest.mark.hostile_cli
def test_an_inertial_that_does_not_parse_is_one_line_on_the_cli(tmp_path, capsys, case, bad, key):
    err = _one_line_exit_2(capsys, ["run", _scenario(tmp_path, _write(tmp_path, chain(2, **bad)))])
    assert "link 'l1'" in err and key in err


def test_the_inertial_numbers_urdfdom_reads_still_load(tmp_path):
    robot = ca.load_robot(_write(tmp_path, chain(2, mass=" 2.5", izz="+1.5E-2", ixx=".01", origin='xyz="0 1. 0"')))
    assert robot.model.inertias[2].mass == pytest.approx(2.5)


# ------------------------------------------------------------------ axes
@pytest.mark.parametrize(("case", "text", "said"), AXES, ids=[c[0] for c in AXES])
@pytest.mark.hostile_cli
def test_a_zero_axis_is_named_not_a_massless_joint(tmp_path, capsys, case, text, said):
    urdf = _write(tmp_path, text)
    with pytest.raises(RobotModelError) as info:
        ca.load_robot(urdf)
    assert said in str(info.value) and "axis" in str(info.value) and "no mass" not in str(info.value)
    err = _one_line_exit_2(capsys, ["run", _scenario(tmp_path, urdf)])
    assert "axis" in err and "no mass" not in err


@pytest.mark.hostile_api
def test_a_nan_mass_is_named_not_a_massless_joint(tmp_path):
    with pytest.raises(RobotModelError) as info:
        ca.load_robot(_write(tmp_path, chain(2, mass="nan")))
    assert "mass" in str(info.value) and "no mass" not in str(info.value)


# ------------------------------------------------------------------ paths that are not files
def _fifo(tmp_path: Path) -> Path:
    path = tmp_path / "fifo.urdf"
    os.mkfifo(path)
    return path


NOT_FILES = [
    ("directory", lambda tmp: tmp, "is a directory"),
    ("directory-with-suffix", lambda tmp: (tmp / "d.urdf").mkdir() or tmp / "d.urdf", "is a directory"),
    ("fifo", _fifo, "is a FIFO"),
    ("dev-zero", lambda tmp: Path("/dev/zero"), "character device"),
    ("link-to-dev-zero", lambda tmp: (tmp / "z.urdf").symlink_to("/dev/zero") or tmp / "z.urdf", "character device"),
]


@pytest.mark.parametrize(("case", "make", "said"), NOT_FILES, ids=[c[0] for c in NOT_FILES])
@pytest.mark.hostile_cli
def test_a_path_that_is_not_a_file_says_what_it_is(tmp_path, capsys, case, make, said):
    path = make(tmp_path)
    with pytest.raises(CyclicArmError) as info:
        ca.load_robot(path)
    assert said in str(info.value) and "does not exist" not in str(info.value)
    err = _one_line_exit_2(capsys, ["run", _scenario(tmp_path, path)])
    assert said in err


@pytest.mark.hostile_api
def test_a_missing_file_still_says_it_does_not_exist(tmp_path):
    with pytest.raises(ca.RobotNotFound, match="does not exist"):
        ca.load_robot(tmp_path / "nope.urdf")
