"""Defaults that the README and the scripts state must be the ones that hold."""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest
from problems import ROOT

import cyclic_arm as ca
from cyclic_arm.errors import RobotModelError
from cyclic_arm.robot.catalog import BUNDLED_ROBOTS, example_robot_names

SCREENSHOTS = ROOT / "examples" / "make_screenshots.py"


def _path_parts(expr: ast.expr, assigned: dict[str, ast.expr]) -> list[str]:
    """The string parts of ``ROOT_EXPR / "a" / "b"`` (through ``str(...)`` and module-level names)."""
    if isinstance(expr, ast.Call) and expr.args:  # str(...)
        return _path_parts(expr.args[0], assigned)
    if isinstance(expr, ast.Name) and expr.id in assigned:
        return _path_parts(assigned[expr.id], assigned)
    if isinstance(expr, ast.BinOp) and isinstance(expr.right, ast.Constant):
        return [*_path_parts(expr.left, assigned), expr.right.value]
    return []  # Path(__file__).resolve().parent.parent: the repository root


def _out_default() -> Path:
    """The directory ``make_screenshots.py --out`` defaults to, read from its parser (the script is not run)."""
    tree = ast.parse(SCREENSHOTS.read_text())
    assigned = {t.id: node.value for node in tree.body if isinstance(node, ast.Assign)
                for t in node.targets if isinstance(t, ast.Name)}
    for node in ast.walk(tree):
        if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "add_argument"
                and node.args and isinstance(node.args[0], ast.Constant) and node.args[0].value == "--out"):
            default = next(k.value for k in node.keywords if k.arg == "default")
            return ROOT.joinpath(*_path_parts(default, assigned))
    raise AssertionError("make_screenshots.py has no --out argument")


def test_make_screenshots_writes_where_its_docstring_and_the_readme_say():
    out = _out_default()
    doc = ast.get_docstring(ast.parse(SCREENSHOTS.read_text()))
    assert f"{out.relative_to(ROOT).as_posix()}/two_link_cycle.png" in doc
    readme_images = re.findall(r"!\[[^\]]*\]\(([^)]+\.png)\)", (ROOT / "README.md").read_text())
    assert readme_images, "the README shows no image"
    assert {(ROOT / p).parent for p in readme_images} == {out}


def test_the_readme_load_comment_holds_for_each_name_it_suggests():
    lines = (ROOT / "README.md").read_text().splitlines()
    at = next(i for i, ln in enumerate(lines) if "ca.load_robot(" in ln and "#" in ln)
    comment = lines[at].split("#", 1)[1]
    for ln in lines[at + 1:]:  # the comment may go on, on lines of its own
        if not ln.lstrip().startswith("#"):
            break
        comment += " " + ln.lstrip().lstrip("#")
    known = set(BUNDLED_ROBOTS) | set(example_robot_names())
    names = [n for n in re.findall(r'"([a-z0-9_]+)"', comment) if n in known]
    assert "panda" in names
    for name in names:
        locks = re.findall(r'"' + name + r'"[^"]*?locked_joints', comment)
        if locks:  # the comment says which joints to lock: it must be needed
            with pytest.raises(RobotModelError):
                ca.load_robot(name)
        else:  # offered as is: it must load as is
            ca.load_robot(name)
