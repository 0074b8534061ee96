"""Exported pages run in headless Chromium with no uncaught exception and no console error.

A screenshot shows whether something is drawn, not whether the script stopped half-way: a
page whose mesh three.js cannot merge logs an error, then throws, and may still show the
grid. These tests read the page's console instead (:func:`cyclic_arm.viz.browser.check_page`).
"""

from __future__ import annotations

from pathlib import Path

import pytest

import cyclic_arm as ca
from cyclic_arm.robot.catalog import bundled_urdf
from cyclic_arm.viz.browser import check_page, find_chromium
from cyclic_arm.viz.html import export_html

pytestmark = [
    pytest.mark.browser,
    pytest.mark.skipif(
        find_chromium() is None, reason="no chromium executable (Debian: apt-get install chromium; .ci/run installs it)"
    ),
]

#: Two groups of one triangle [m] each: the first names texture coordinates, the second none
#: (as pybullet's panda hand and links 5 and 6 do).
MIXED_OBJ = """\
v 0 0 0
v 0.05 0 0
v 0 0.05 0
v 0 0 0.05
vt 0 0
vt 1 0
vt 0 1
vn 0 0 1
vn 1 0 0
g textured
f 1/1/1 2/2/1 3/3/1
g plain
f 1//2 3//2 4//2
"""


def mixed_obj_arm(root: Path) -> Path:
    """The bundled two-link arm with its tip sphere drawn as :data:`MIXED_OBJ`."""
    mesh = root / "meshes" / "tip.obj"
    mesh.parent.mkdir(parents=True, exist_ok=True)
    mesh.write_text(MIXED_OBJ)
    text = bundled_urdf("two_link_paper").read_text()
    sphere = '<geometry><sphere radius="0.03"/></geometry>'
    assert sphere in text
    urdf = root / "arm.urdf"
    urdf.write_text(text.replace(sphere, '<geometry><mesh filename="meshes/tip.obj"/></geometry>'))
    return urdf


def test_the_checker_reports_an_uncaught_exception_and_a_console_error(tmp_path):
    bad = tmp_path / "bad.html"
    bad.write_text(
        '<html><head></head><body><script>console.log("fine"); console.error("merge failed");'
        " setTimeout(function () { null.x = 1; }, 50);</script></body></html>"
    )
    report = check_page(bad, virtual_time_ms=500)
    assert not report.ok
    assert len(report.uncaught) == 1 and "Cannot set properties of null" in report.uncaught[0]
    assert report.errors == ("merge failed",)
    assert "fine" in report.console
    good = tmp_path / "good.html"
    good.write_text('<html><head></head><body><script>console.log("fine");</script></body></html>')
    assert check_page(good, virtual_time_ms=500).ok


def test_a_mesh_whose_groups_disagree_on_texture_coordinates_draws_without_error(tmp_path, short_run):
    robot = ca.load_robot(mixed_obj_arm(tmp_path / "arm"))
    page = export_html(robot, short_run, tmp_path / "page.html", fps=5)
    report = check_page(page)
    assert report.ok, report.summary()
