import subprocess
import sys

import numpy as np
import pytest
import umsgpack

from cyclic_arm.viz.html import animated_scene, export_html


def _animation(rec):
    anims = [umsgpack.unpackb(c) for c in rec.scene_commands()]
    return [a for a in anims if a["type"] == "set_animation"]


def test_default_export_shows_first_and_last_cycle_under_10_mb(tmp_path, two_link_robot, default_run,
                                                               two_link_scenario):
    path = export_html(two_link_robot, default_run, tmp_path / "run.html")
    size = path.stat().st_size
    assert 800_000 < size < 10_000_000  # viewer bundle inside, well under the 10 MB budget
    scene = animated_scene(two_link_robot, default_run)
    assert [c.cycle for c in scene.scene.clips] == [1, 40]
    assert scene.frames == 2 * (int(3.0 * 30) + 1)  # two 3 s cycles at 30 frames/s
    (anim,) = _animation(scene.recorder)
    assert anim["options"]["play"] is True
    tracks = {a["path"]: a["clip"] for a in anim["animations"]}
    link2 = tracks["/meshcat/cyclic_arm/arm/visuals/link2_0"]
    keys = next(t for t in link2["tracks"] if t["name"] == ".quaternion")["keys"]
    assert len(keys) == scene.frames
    q = np.array([k["value"] for k in keys])
    assert np.ptp(q, axis=0).max() > 0.1  # the arm turns during the animation
    # the last cycle's trace appears when its clip starts; the first one's is always shown
    f = scene.frames // 2
    for h, expected in ((1, [(0, True), (f, True)]), (40, [(0, False), (f, True)])):
        (vis,) = tracks[f"/meshcat/cyclic_arm/traces/cycle{h}"]["tracks"]
        assert vis["name"] == ".visible" and vis["type"] == "boolean"
        assert [(k["time"], k["value"]) for k in vis["keys"]] == expected


def test_show_cycles_selects_clips_and_all_40_still_fit(tmp_path, two_link_robot, default_run, two_link_scenario):
    scene = animated_scene(two_link_robot, default_run, cycles=(1, 10, 40))
    assert [c.cycle for c in scene.scene.clips] == [1, 10, 40]
    paths = {umsgpack.unpackb(c)["path"] for c in scene.recorder.scene_commands()}
    assert {f"/meshcat/cyclic_arm/traces/cycle{h}" for h in (1, 10, 40)} <= paths
    every = export_html(two_link_robot, default_run, tmp_path / "all.html", cycles=range(1, 41))
    assert every.stat().st_size < 10_000_000


def test_cli_demo_html_with_show_cycles(tmp_path):
    out = tmp_path / "demo.html"
    proc = subprocess.run([sys.executable, "-m", "cyclic_arm.cli", "demo", "--cycles", "10", "--html", str(out),
                           "--show-cycles", "1,5,10"], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert "cycles 1, 5, 10" in proc.stdout
    text = out.read_text()
    assert "MeshCat.Viewer" in text and "handle_command_bytearray" in text
    assert 800_000 < out.stat().st_size < 10_000_000


@pytest.mark.parametrize("argv, msg", [
    (["--html", "x.html", "--show-cycles", "3"], "--show-cycles: cycle 3 is beyond the 2 cycles"),
    (["--show-cycles", "1"], "--show-cycles: only applies with --viz or --html"),
    (["--viz", "--speed", "0"], "--speed: must be a finite number > 0"),
    (["--html", "x.html", "--show-cycles", "a"], "'a' is not an integer"),
])
@pytest.mark.hostile_cli
def test_cli_refuses_bad_view_flags_with_exit_2(tmp_path, monkeypatch, capsys, argv, msg):
    from cyclic_arm.cli.app import main

    monkeypatch.chdir(tmp_path)
    assert main(["demo", "--cycles", "2", *argv]) == 2
    err = capsys.readouterr().err
    assert msg in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "x.html").exists()


def test_show_inlines_the_same_page_in_an_iframe(two_link_robot, default_run):
    import html as html_lib

    from cyclic_arm.viz import animated_scene, show

    inline = show(two_link_robot, default_run, cycles=(1,), height=300)
    markup = inline._repr_html_()
    assert markup.startswith('<iframe srcdoc="') and 'height="300"' in markup
    page = html_lib.unescape(markup.split('srcdoc="', 1)[1].split('" width=', 1)[0])
    exported = animated_scene(two_link_robot, default_run, cycles=(1,)).html()
    assert page.startswith("<!DOCTYPE html>") and page.endswith("</html>\n")
    assert abs(len(page) - len(exported)) < 1e-3 * len(exported)  # the same page, up to meshcat's object ids
    assert '"' not in markup.split('srcdoc="', 1)[1].split('" width=', 1)[0]  # quoted: the attribute cannot end early
