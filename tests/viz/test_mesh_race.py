"""The bytes the mesh guard checked are the bytes the page holds: a file swapped after the check is never read.

A mesh inside the URDF's directory is swapped for a symbolic link to a file outside it (or
its folder for a link to another folder) right after the k-th look at its path (a ``stat``,
``lstat`` or ``open``, from a hook on those calls), for k = 1, 2, ... 20: at the guard's
first open, and at every moment between two looks a loader takes. A loader that opens the
path again after the guard (Pinocchio, then meshcat) would embed the planted file. Every
time, the page never holds the planted bytes: either the export is refused with one line
(the file changed while it was checked) or the page holds the original mesh.
"""

from __future__ import annotations

import base64
import builtins
import io
import os
import re
import warnings
from pathlib import Path

import pytest
from problems import scenario_text

import cyclic_arm as ca
from cyclic_arm.cli.app import main
from cyclic_arm.robot import MeshPathError
from cyclic_arm.robot.catalog import bundled_urdf
from cyclic_arm.scenario import build, load_scenario
from cyclic_arm.viz import export_html

#: In the planted file only: found in a page only if the planted file was embedded.
PLANTED = "planted-7d1e0b44-do-not-publish"
#: In the arm's own mesh: the page holds it when the export went through.
ORIGINAL = "original-mesh-52ac9e10"


def _obj(marker: str) -> str:
    """A one-triangle OBJ [m] with ``marker`` as a comment line."""
    return f"# {marker}\nv 0 0 0\nv 0.05 0 0\nv 0 0.05 0\nf 1 2 3\n"


def _arm(root: Path) -> tuple[Path, Path, Path]:
    """root/d/arm.urdf whose tip is root/d/meshes/tip.obj, and the planted root/secret/tip.obj outside it."""
    mesh = root / "d" / "meshes" / "tip.obj"
    mesh.parent.mkdir(parents=True)
    mesh.write_text(_obj(ORIGINAL))
    planted = root / "secret" / "tip.obj"
    planted.parent.mkdir()
    planted.write_text(_obj(PLANTED))
    text = bundled_urdf("two_link_paper").read_text()
    sphere = '<geometry><sphere radius="0.03"/></geometry>'
    assert sphere in text
    urdf = root / "d" / "arm.urdf"
    urdf.write_text(text.replace(sphere, '<geometry><mesh filename="meshes/tip.obj"/></geometry>'))
    return urdf, mesh, planted


def _swap_file(mesh: Path, planted: Path) -> None:
    tmp = mesh.with_name(".swap")
    os.symlink(planted, tmp)
    os.replace(tmp, mesh)  # atomic: the path names the link from now on


def _swap_folder(mesh: Path, planted: Path) -> None:
    os.rename(mesh.parent, mesh.parent.with_name("meshes.orig"))
    os.symlink(planted.parent, mesh.parent)


class SwapAtLook:
    """Calls ``swap`` right after the ``k``-th stat, lstat or open of ``target`` returns (once)."""

    def __init__(self, monkeypatch, target: Path, swap, k: int = 1) -> None:
        self.target, self.swap, self.k, self.looks = os.fspath(target), swap, k, 0
        for owner, name in ((os, "stat"), (os, "lstat"), (os, "open"), (builtins, "open"), (io, "open")):
            monkeypatch.setattr(owner, name, self._hooked(getattr(owner, name)))

    def _hooked(self, call):
        def hooked(path, *args, **kwargs):
            out = call(path, *args, **kwargs)
            if isinstance(path, (str, os.PathLike)) and os.fspath(path) == self.target:
                self.looks += 1
                if self.looks == self.k:
                    self.swap()
            return out

        return hooked


def _decoded(page: str) -> bytes:
    """The page's meshcat commands, decoded (they are embedded as base64 strings), and the page itself."""
    found = [s for s in re.findall(r'"([A-Za-z0-9+/]{16,}={0,2})"', page) if len(s) % 4 == 0]
    return b"".join(base64.b64decode(s) for s in found) + page.encode()


@pytest.fixture(scope="module")
def arm_run(tmp_path_factory):
    """A one-cycle recorded run of the arm with the mesh tip (the same arm every repetition loads)."""
    root = tmp_path_factory.mktemp("run")
    urdf, _, _ = _arm(root)
    path = root / "s.toml"
    path.write_text(scenario_text(cycles=1).replace('name = "two_link_paper"', f'urdf = "{urdf}"'))
    b = build(load_scenario(path))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return ca.simulate(
            b.robot,
            b.controller,
            b.options.replace(record=True),
            plant=b.plant,
            disturbance=b.disturbance,
            inner=b.inner,
        )


def _export(monkeypatch, root: Path, res, swap, k: int) -> tuple[str | None, str, int]:
    """Export the run of a fresh arm under ``root``, ``swap`` at the k-th look at its mesh: (page, refusal, looks)."""
    urdf, mesh, planted = _arm(root)
    robot = ca.load_robot(urdf)
    out = root / "page.html"
    with monkeypatch.context() as m:
        hook = SwapAtLook(m, mesh.resolve(), lambda: swap(mesh, planted), k)
        try:
            export_html(robot, res, out, fps=5)
        except MeshPathError as exc:
            refusal = str(exc)
        else:
            refusal = ""
    return (out.read_text() if out.exists() else None), refusal, hook.looks


@pytest.mark.parametrize("swap", [_swap_file, _swap_folder], ids=["file-for-link", "folder-for-link"])
@pytest.mark.hostile_api
def test_a_mesh_swapped_at_any_look_never_reaches_the_page(tmp_path, monkeypatch, arm_run, swap):
    swapped = 0
    for k in range(1, 21):
        page, refusal, looks = _export(monkeypatch, tmp_path / f"try{k}", arm_run, swap, k)
        swapped += looks >= k
        assert page is None or PLANTED.encode() not in _decoded(page), (
            f"swap at look {k}: the planted file is in the page"
        )
        assert page is not None or ("changed while it was checked" in refusal or "outside" in refusal), refusal
        if page is not None:
            assert ORIGINAL.encode() in _decoded(page) or looks < k
    assert swapped >= 1  # the guard's first open at least


def _open_then_swap(real_open, mesh: Path, planted: Path, opened: list):
    """``os.open`` that swaps ``mesh`` for a link to ``planted`` right after its first open of ``mesh`` returns."""

    def hooked(path, *args, **kwargs):
        fd = real_open(path, *args, **kwargs)
        if not opened and isinstance(path, (str, os.PathLike)) and Path(path) == mesh.resolve():
            opened.append(path)
            _swap_file(mesh, planted)
        return fd

    return hooked


@pytest.mark.hostile_api
def test_a_swap_after_the_guard_opened_the_mesh_leaves_the_original_in_the_page(tmp_path, monkeypatch, arm_run):
    for i in range(5):
        root = tmp_path / f"try{i}"
        urdf, mesh, planted = _arm(root)
        robot = ca.load_robot(urdf)
        opened: list = []
        with monkeypatch.context() as m:
            m.setattr(os, "open", _open_then_swap(os.open, mesh, planted, opened))
            export_html(robot, arm_run, root / "page.html", fps=5)
        assert opened, "the guard never opened the mesh"
        page = _decoded((root / "page.html").read_text())
        assert PLANTED.encode() not in page and ORIGINAL.encode() in page


@pytest.mark.hostile_cli
def test_a_swapped_mesh_is_one_line_on_the_cli(tmp_path, monkeypatch, capsys):
    urdf, mesh, planted = _arm(tmp_path)
    path = tmp_path / "s.toml"
    path.write_text(scenario_text(cycles=1).replace('name = "two_link_paper"', f'urdf = "{urdf}"'))
    out = tmp_path / "page.html"
    SwapAtLook(monkeypatch, mesh.resolve(), lambda: _swap_file(mesh, planted))
    code = main(["run", str(path), "--html", str(out)])
    err = capsys.readouterr().err
    assert not out.exists() or PLANTED.encode() not in _decoded(out.read_text())
    assert code == 2 and err.count("\n") == 1 and err.startswith("error: robot.package_dirs: "), err


def test_the_copies_live_in_a_private_directory(tmp_path):
    urdf, mesh, _ = _arm(tmp_path)
    robot = ca.load_robot(urdf)
    copies = robot.mesh_copies()
    (copy,) = [Path(o.meshPath) for o in robot.visual_model().geometryObjects if o.meshPath.endswith(".obj")]
    assert copy.is_relative_to(copies.directory) and copies.source(copy) == mesh.resolve()
    assert os.stat(copies.directory).st_mode & 0o077 == 0
    assert copy.read_bytes() == mesh.read_bytes()
