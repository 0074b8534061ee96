"""Wavefront OBJ meshes made uniform in their texture coordinates, for the viewer.

meshcat's OBJ loader (three.js) builds one geometry per group and then merges them into one
mesh; the merge refuses geometries whose attributes differ, and a group whose faces carry no
texture index has no ``uv`` attribute while one whose faces do has one. The page's script
then stops (``mergeBufferGeometries() failed``) and nothing is drawn. The viewer does not read
URDF textures, so the texture coordinates of a mesh whose faces disagree are dropped: the
``vt`` records go, and every face vertex keeps its position and normal indices
(``v/vt/vn`` → ``v//vn``, ``v/vt`` → ``v``). A file whose faces all agree is left as it is.
"""

from __future__ import annotations

__all__ = ["uniform_texture_coordinates"]


def _has_texture(token: bytes) -> bool:
    """Whether the face vertex ``token`` (``v``, ``v/vt``, ``v//vn`` or ``v/vt/vn``) names a texture index."""
    parts = token.split(b"/")
    return len(parts) >= 2 and parts[1] != b""


def _drop_texture(token: bytes) -> bytes:
    parts = token.split(b"/")
    if len(parts) >= 3 and parts[2]:
        return parts[0] + b"//" + parts[2]
    return parts[0]


def _is(line: bytes, keyword: bytes) -> bool:
    return line.startswith(keyword) and line[len(keyword) : len(keyword) + 1] in (b" ", b"\t")


def uniform_texture_coordinates(data: bytes) -> bytes:
    """The OBJ text ``data``, with its texture coordinates dropped when some face vertices lack them.

    Args:
        data: the bytes of a Wavefront OBJ file.

    Returns:
        ``data`` itself when every face vertex names a texture index, or none does; else the
        same file without ``vt`` records and with no texture index in any face.
    """
    lines = data.splitlines(keepends=True)
    with_vt = without_vt = False
    for line in lines:
        stripped = line.lstrip()
        if _is(stripped, b"f"):
            for token in stripped.split()[1:]:
                if _has_texture(token):
                    with_vt = True
                else:
                    without_vt = True
            if with_vt and without_vt:
                break
    if not (with_vt and without_vt):
        return data
    out = []
    for line in lines:
        stripped = line.lstrip()
        if _is(stripped, b"vt"):
            continue
        if _is(stripped, b"f"):
            body = stripped.rstrip(b"\r\n")
            ending = stripped[len(body) :]
            tokens = body.split()
            line = b" ".join([tokens[0], *(_drop_texture(t) for t in tokens[1:])]) + ending
        out.append(line)
    return b"".join(out)
