"""Names from a URDF never become inherited keys in the page's script: ``__proto__`` and its kin stay names.

meshcat's page keeps each scene node's children (and dat.gui its folders) in plain
JavaScript objects keyed by path component, and takes whatever a key finds for a node; a
frame or link named ``__proto__`` or ``constructor`` found ``Object.prototype`` or the
``Object`` function there, and the page stopped with ``n.find is not a function``. Every
path component made from a name now goes through :func:`~cyclic_arm.viz.scene.scene_key`.
The browser tests load the exported page in headless Chromium and read its console.
"""

from __future__ import annotations

import json
import subprocess
import tempfile
from pathlib import Path

import meshcat
import numpy as np
import pytest
import umsgpack
from viz.test_trace_frames import HAND

from cyclic_arm.cli.app import main
from cyclic_arm.scenario import load_scenario, load_scenario_robot
from cyclic_arm.viz.browser import find_chromium
from cyclic_arm.viz.clips import CycleClip
from cyclic_arm.viz.recorder import SceneRecorder
from cyclic_arm.viz.scene import CycleScene

#: Object.prototype's own property names in ECMAScript (with Annex B); checked against Chromium below.
PROTOTYPE = {"__proto__", "__defineGetter__", "__defineSetter__", "__lookupGetter__", "__lookupSetter__",
             "constructor", "hasOwnProperty", "isPrototypeOf", "propertyIsEnumerable", "toLocaleString",
             "toString", "valueOf"}

SCENARIO = """[robot]
urdf = "hand.urdf"
gravity = false
[cycle]
points = [[0.0, 0.3, -0.3], [0.5, -0.2, 0.2]]
durations = [1.0, 1.0]
[viz]
frames = {frames}
"""


def _hand(folder: Path, right: str, left: str = "finger_left") -> Path:
    """The branched hand of the trace tests, its two finger links renamed; returns the scenario's path."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "hand.urdf").write_text(HAND.replace("finger_right", right).replace("finger_left", left))
    path = folder / "hand.toml"
    path.write_text(SCENARIO.format(frames=json.dumps(["palm", right, left])))
    return path


def _paths(folder: Path, right: str, left: str = "finger_left") -> tuple[set[str], CycleScene]:
    sc = load_scenario(str(_hand(folder, right, left)))
    robot = load_scenario_robot(sc.robot)
    rec = SceneRecorder()
    samples = np.array([[0.0, 0.3, -0.3], [0.2, 0.1, -0.1], [0.5, -0.2, 0.2]])
    clip = CycleClip(cycle=1, t=np.array([0.0, 1.0, 2.0]), q=samples, samples=samples)
    scene = CycleScene(meshcat.Visualizer(window=rec), robot, [clip], samples[[0, 2]], trace_frames=sc.viz.frames)
    return {c["path"] for c in map(umsgpack.unpackb, rec.scene_commands())}, scene


NAMES = [*sorted(PROTOTYPE), "constructor~", "a/constructor", "toString/valueOf"]


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.hostile_api
def test_no_path_component_is_an_inherited_javascript_key(tmp_path, name):
    paths, scene = _paths(tmp_path, name)
    components = {part for p in paths for part in p.split("/") if part}
    assert not components & PROTOTYPE, sorted(components & PROTOTYPE)
    trace = scene.trace_path(1, name)
    assert f"/meshcat/{trace}" in paths  # the named frame's trace is drawn, under its guarded name


@pytest.mark.hostile_api
def test_names_stay_apart_after_guarding(tmp_path):
    paths, scene = _paths(tmp_path, "constructor", left="constructor~")
    right, left = scene.trace_path(1, "constructor"), scene.trace_path(1, "constructor~")
    assert right.endswith("/constructor~") and left.endswith("/constructor~~")
    assert {f"/meshcat/{right}", f"/meshcat/{left}"} <= paths
    visuals = sorted(p.rsplit("/", 1)[1] for p in paths if "/arm/visuals/" in p)
    assert visuals == ["constructor_0", "constructor~_0", "palm_0"]  # geometry names end in _<i>: kept as they are


# ---------------------------------------------------------------- in Chromium

pytestmark_browser = pytest.mark.skipif(
    find_chromium() is None, reason="no chromium executable (Debian: apt-get install chromium; .ci/run installs it)")


def _chromium(page: Path, budget_ms: int = 3000) -> tuple[str, list[str]]:
    """The DOM after ``budget_ms`` of page time, and the console lines of a page in headless Chromium."""
    with tempfile.TemporaryDirectory(prefix="cyclic_arm_chromium_") as profile:
        cmd = [find_chromium(), "--headless", "--no-sandbox", "--disable-gpu", "--enable-unsafe-swiftshader",
               "--disable-quic", "--no-first-run", "--disable-background-networking", "--disable-component-update",
               "--disable-sync", f"--user-data-dir={profile}", "--enable-logging=stderr", "--v=0",
               f"--virtual-time-budget={budget_ms}", "--dump-dom", page.resolve().as_uri()]
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=180, stdin=subprocess.DEVNULL)
    console = [line for line in proc.stderr.splitlines() if ":CONSOLE" in line]
    return proc.stdout, console


@pytest.mark.browser
@pytestmark_browser
def test_chromium_has_exactly_these_inherited_keys(tmp_path):
    page = tmp_path / "keys.html"
    page.write_text("<!DOCTYPE html><html><body><pre id='k'></pre><script>document.getElementById('k').textContent"
                    " = JSON.stringify(Object.getOwnPropertyNames(Object.prototype).sort());</script></body></html>")
    dom, _ = _chromium(page, 500)
    keys = json.loads(dom.split("<pre id=\"k\">", 1)[1].split("</pre>", 1)[0])
    assert set(keys) == PROTOTYPE


@pytest.mark.browser
@pytestmark_browser
@pytest.mark.parametrize("name", ["__proto__", "constructor", "hasOwnProperty"])
@pytest.mark.hostile_api
def test_the_exported_page_runs_with_a_frame_named_after_a_javascript_key(tmp_path, name, capsys):
    scenario = _hand(tmp_path, name)
    html = tmp_path / "run.html"
    assert main(["run", str(scenario), "--cycles", "2", "--html", str(html)]) == 0, capsys.readouterr().err
    dom, console = _chromium(html)
    errors = [line for line in console if "Uncaught" in line or "Error" in line]
    assert not errors, errors
    # the viewer's controls list the scene tree: the guarded trace node is there, below cycle1
    assert f">{name}~<" in dom and ">cycle1<" in dom and ">finger_left<" in dom
