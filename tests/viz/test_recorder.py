import base64
import re

import meshcat
import meshcat.geometry as mg
import numpy as np
import umsgpack

from cyclic_arm.viz.recorder import SceneRecorder


def _decoded(rec):
    return [umsgpack.unpackb(c) for c in rec.scene_commands()]


def test_recorder_keeps_the_latest_transform_and_honours_delete():
    rec = SceneRecorder()
    vis = meshcat.Visualizer(window=rec)
    vis["a"].set_object(mg.Sphere(0.1))
    vis["a"].set_transform(np.diag([1.0, 1.0, 1.0, 1.0]))
    last = np.eye(4)
    last[:3, 3] = [1.0, 2.0, 3.0]
    vis["a"].set_transform(last)
    vis["b"].set_object(mg.Box([1, 1, 1]))
    vis["b"].delete()
    cmds = _decoded(rec)
    kinds = [(c["type"], c["path"]) for c in cmds]
    assert kinds == [("set_object", "/meshcat/a"), ("set_transform", "/meshcat/a")]
    np.testing.assert_allclose(cmds[1]["matrix"][12:15], [1.0, 2.0, 3.0])


def test_html_embeds_viewer_and_every_command_in_order():
    rec = SceneRecorder()
    vis = meshcat.Visualizer(window=rec)
    vis["x"].set_object(mg.Sphere(0.2))
    vis["x"].set_property("visible", False)
    html = rec.get_scene(title="t<est")
    assert "MeshCat.Viewer" in html and "<title>test</title>" in html
    assert len(html) > 800_000  # the viewer bundle is inside: no server, no network
    blobs = re.findall(r'^"([A-Za-z0-9+/=]+)",?$', html, flags=re.M)
    decoded = [umsgpack.unpackb(base64.b64decode(b)) for b in blobs]
    assert [d["type"] for d in decoded] == ["set_object", "set_property"]
    assert "http://" not in html.split("<script>")[0]
