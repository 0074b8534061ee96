"""An in-process meshcat "window" that records the scene and writes it as static HTML.

meshcat's own ``Visualizer.static_html()`` asks a running server for the scene. For
the offline export no server is needed: :class:`SceneRecorder` stands in for
meshcat's ``ViewerWindow``, keeps the latest command per scene node (as the server's
scene tree does), and emits one HTML file holding the viewer's JavaScript and every
command, replayed in order when the page loads. No socket is ever opened.
"""

from __future__ import annotations

import base64
from importlib import resources
from typing import Any

import meshcat
import umsgpack

__all__ = ["SceneRecorder"]


class _Node:
    """One node of the recorded scene tree."""

    __slots__ = ("animation", "children", "object", "properties", "transform")

    def __init__(self) -> None:
        self.children: dict[str, _Node] = {}
        self.object: bytes | None = None
        self.transform: bytes | None = None
        self.properties: list[bytes] = []
        self.animation: bytes | None = None

    def find(self, parts: list[str]) -> _Node:
        node = self
        for p in parts:
            node = node.children.setdefault(p, _Node())
        return node

    def walk(self):
        yield self
        for child in self.children.values():
            yield from child.walk()


def _viewer_js() -> str:
    """The meshcat viewer bundle (``main.min.js``) shipped with the meshcat package."""
    return resources.files(meshcat).joinpath("viewer/dist/main.min.js").read_text(encoding="utf-8")


class SceneRecorder:
    """Drop-in for meshcat's ``ViewerWindow`` that records instead of sending.

    Use it as ``meshcat.Visualizer(window=SceneRecorder())``; everything drawn through
    that visualizer (including Pinocchio's ``MeshcatVisualizer``) lands here.
    """

    web_url = "file://"

    def __init__(self) -> None:
        self.tree = _Node()
        self.commands = 0

    # --- the ViewerWindow interface used by meshcat.Visualizer and Pinocchio
    def send(self, command: Any) -> None:
        """Record one meshcat command (anything with ``lower()``)."""
        data = command.lower()
        kind = data["type"]
        packed = umsgpack.packb(data)
        parts = [p for p in str(data.get("path", "")).split("/") if p]
        self.commands += 1
        if kind == "delete":
            if parts:
                self.tree.find(parts[:-1]).children.pop(parts[-1], None)
            else:
                self.tree = _Node()
            return
        node = self.tree.find(parts)
        if kind == "set_object":
            node.object, node.properties = packed, []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        else:  # capture_image and the like have no meaning offline
            self.commands -= 1

    def open(self) -> SceneRecorder:
        """Nothing to open: the scene is written by :meth:`get_scene`."""
        return self

    def wait(self) -> str:
        """No browser to wait for."""
        return "ok"

    def close(self) -> None:
        """Nothing to close."""

    # --- output
    def scene_commands(self) -> list[bytes]:
        """The recorded commands in replay order (objects, properties, transforms, animation)."""
        out: list[bytes] = []
        for node in self.tree.walk():
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
        out.extend(node.animation for node in self.tree.walk() if node.animation is not None)
        return out

    def get_scene(self, title: str = "cyclic_arm") -> str:
        """Self-contained HTML: viewer bundle plus the recorded commands, replayed in order."""
        cmds = ",\n".join(f'"{base64.b64encode(c).decode("ascii")}"' for c in self.scene_commands())
        title = title.replace("<", "").replace("&", "")
        return f"""<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>
{_viewer_js()}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
var commands = [
{cmds}
];
for (var i = 0; i < commands.length; i++) {{
  var raw = atob(commands[i]);
  var bytes = new Uint8Array(raw.length);
  for (var j = 0; j < raw.length; j++) {{ bytes[j] = raw.charCodeAt(j); }}
  viewer.handle_command_bytearray(bytes);
}}
</script>
</body>
</html>
"""
