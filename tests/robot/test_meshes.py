"""Which mesh files a URDF may make us read (and embed in an exported HTML page)."""

from __future__ import annotations

import base64
import re
from pathlib import Path

import pytest
from problems import scenario_text

import cyclic_arm as ca
from cyclic_arm.cli.app import main
from cyclic_arm.errors import ConfigError
from cyclic_arm.robot import check_mesh_paths
from cyclic_arm.robot.catalog import bundled_urdf

#: A marker that no robot's mesh contains: found in the page only if the file was embedded.
MARKER = "creds-3f9d2c7a-do-not-publish"
#: A one-triangle OBJ [m], with the marker as a comment line.
OBJ = f"# {MARKER}\nv 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nf 1 2 3\n"


def _urdf_with_mesh(path: Path, mesh: str) -> Path:
    """The bundled two-link arm with its tip sphere replaced by ``mesh``."""
    text = bundled_urdf("two_link_paper").read_text()
    sphere = '<geometry><sphere radius="0.03"/></geometry>'
    assert sphere in text
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text.replace(sphere, f'<geometry><mesh filename="{mesh}"/></geometry>'))
    return path


@pytest.fixture
def planted(tmp_path):
    """tmp/d/r.urdf whose tip mesh is file:// tmp/elsewhere/secret/creds.obj (the URDF's grandparent is tmp)."""
    secret = tmp_path / "elsewhere" / "secret" / "creds.obj"
    secret.parent.mkdir(parents=True)
    secret.write_text(OBJ)
    urdf = _urdf_with_mesh(tmp_path / "d" / "r.urdf", f"file://{secret}")
    return urdf, secret


def _embedded(page: Path) -> bytes:
    """The page's meshcat commands, decoded (they are embedded as base64 strings)."""
    found = [s for s in re.findall(r'"([A-Za-z0-9+/]{16,}={0,2})"', page.read_text()) if len(s) % 4 == 0]
    assert found, "no embedded commands in the page"
    return b"".join(base64.b64decode(s) for s in found)


def _mesh_files(geom, robot) -> list[Path]:
    """The files the meshes of a geometry model were copied from (primitives have names such as CYLINDER).

    The viewers load private copies (read once from the checked descriptor): each copy must be
    inside the robot's private directory and hold the bytes of the file it names.
    """
    copies = robot.mesh_copies()
    out = []
    for g in geom.geometryObjects:
        if Path(g.meshPath).suffix:
            copy = Path(g.meshPath)
            assert copy.is_relative_to(copies.directory)
            source = copies.source(copy)
            if source.suffix.lower() != ".dae":  # a Collada copy names its textures' copies
                assert copy.read_bytes() == source.read_bytes()
            out.append(source)
    return out


def _scenario(tmp_path: Path, urdf: Path, extra: str = "") -> str:
    text = scenario_text(cycles=1).replace('name = "two_link_paper"', f'urdf = "{urdf}"{extra}')
    path = tmp_path / "s.toml"
    path.write_text(text)
    return str(path)


@pytest.mark.hostile_cli
def test_a_mesh_outside_the_urdf_directory_is_not_embedded_in_the_html(tmp_path, planted, capsys):
    urdf, secret = planted
    out = tmp_path / "out.html"
    code = main(["run", _scenario(tmp_path, urdf), "--html", str(out)])
    err = capsys.readouterr().err
    leaked = out.exists() and MARKER.encode() in _embedded(out)
    assert not leaked
    assert code == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("error: robot.package_dirs: ")
    assert str(secret) in err and "package_dirs" in err.split(": ", 2)[2]


def test_naming_the_folder_in_package_dirs_allows_it(tmp_path, planted, capsys):
    urdf, secret = planted
    out = tmp_path / "out.html"
    extra = f'\npackage_dirs = ["{secret.parent}"]'
    assert main(["run", _scenario(tmp_path, urdf, extra), "--html", str(out)]) == 0
    assert MARKER.encode() in _embedded(out)  # the check, not something else, kept it out above


@pytest.mark.hostile_api
def test_the_grandparent_of_the_urdf_is_not_an_allowed_root(planted):
    urdf, _ = planted
    robot = ca.load_robot(str(urdf))
    assert str(urdf.parent.parent) not in robot.package_dirs
    with pytest.raises(ConfigError, match=r"creds\.obj") as info:
        robot.visual_model()
    assert info.value.field == "robot.package_dirs"
    assert isinstance(info.value, ca.RobotModelError)  # older callers catch this one


@pytest.mark.parametrize("mesh", ["package://d/../elsewhere/secret/creds.obj", "../elsewhere/secret/creds.obj"])
@pytest.mark.hostile_api
def test_package_and_relative_uris_cannot_reach_the_grandparent(tmp_path, planted, mesh):
    urdf = _urdf_with_mesh(tmp_path / "d" / "r2.urdf", mesh)
    with pytest.raises(ConfigError, match="package_dirs"):
        ca.load_robot(str(urdf)).visual_model()


@pytest.mark.hostile_api
def test_a_symlink_inside_the_urdf_directory_to_a_file_outside_is_refused(tmp_path, planted):
    _, secret = planted
    link = tmp_path / "d" / "meshes" / "tip.obj"
    link.parent.mkdir()
    link.symlink_to(secret)
    urdf = _urdf_with_mesh(tmp_path / "d" / "r3.urdf", "meshes/tip.obj")
    with pytest.raises(ConfigError, match=r"creds\.obj"):
        check_mesh_paths(urdf, (str(urdf.parent),))


def test_a_mesh_inside_the_urdf_directory_is_read(tmp_path):
    mesh = tmp_path / "d" / "meshes" / "tip.obj"
    mesh.parent.mkdir(parents=True)
    mesh.write_text(OBJ)
    urdf = _urdf_with_mesh(tmp_path / "d" / "r.urdf", "meshes/tip.obj")
    robot = ca.load_robot(str(urdf))
    assert check_mesh_paths(urdf, robot.package_dirs) == [mesh.resolve()]
    assert _mesh_files(robot.visual_model(), robot) == [mesh.resolve()]


@pytest.mark.hostile_api
def test_a_dae_texture_outside_the_roots_is_refused(tmp_path, planted):
    _, secret = planted
    dae = tmp_path / "d" / "meshes" / "tip.dae"
    dae.parent.mkdir(parents=True)
    dae.write_text('<?xml version="1.0"?><COLLADA xmlns="http://www.collada.org/2005/11/COLLADASchema" '
                   f'version="1.4.1"><library_images><image id="i"><init_from>{secret}</init_from></image>'
                   "</library_images></COLLADA>")
    urdf = _urdf_with_mesh(tmp_path / "d" / "r.urdf", "meshes/tip.dae")
    with pytest.raises(ConfigError, match=r"creds\.obj"):
        check_mesh_paths(urdf, (str(urdf.parent),))


@pytest.mark.parametrize(("name", "locked"), [("ur5", ()), ("panda", ("panda_finger_joint1", "panda_finger_joint2"))])
def test_example_robot_data_meshes_stay_inside_its_package(name, locked):
    robot = ca.load_robot(name, locked_joints=locked)
    paths = _mesh_files(robot.visual_model(), robot)
    assert paths and all(p.is_file() for p in paths)
    package = Path(robot.urdf_path).resolve().parents[3]
    assert package.name == "example-robot-data"
    assert all(p.is_relative_to(package) for p in paths)
