"""OBJ meshes whose faces disagree on texture coordinates are copied without them; others as they are."""

from __future__ import annotations

from pathlib import Path

import pytest

from cyclic_arm.robot.meshes import copy_meshes
from cyclic_arm.robot.obj import uniform_texture_coordinates

#: Two groups: one whose faces name texture coordinates, one whose faces do not.
MIXED = (
    b"mtllib m.mtl\n"
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
    b"vt 0 0\nvt 1 0\nvt 0 1\n"
    b"vn 0 0 1\n"
    b"g textured\nusemtl a\nf 1/1/1 2/2/1 3/3/1\nf 1/1 3/3 4/1\n"
    b"g plain\nf 1//1 3//1 4//1\nf 2 3 4\n"
)
#: The same, written by hand without texture coordinates.
MIXED_WITHOUT_VT = (
    b"mtllib m.mtl\n"
    b"v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\n"
    b"vn 0 0 1\n"
    b"g textured\nusemtl a\nf 1//1 2//1 3//1\nf 1 3 4\n"
    b"g plain\nf 1//1 3//1 4//1\nf 2 3 4\n"
)


def test_mixed_faces_lose_their_texture_coordinates():
    assert uniform_texture_coordinates(MIXED) == MIXED_WITHOUT_VT


def test_crlf_and_negative_indices_are_kept():
    text = b"v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nvt 0 0\r\nf -3/-1 -2/-1 -1/-1\r\nf\t1 2 3\r\n"
    assert uniform_texture_coordinates(text) == b"v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf -3 -2 -1\r\nf 1 2 3\r\n"


@pytest.mark.parametrize(
    "text",
    [
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nvn 0 0 1\nf 1/1/1 2/1/1 3/1/1\ng b\nf 1/1 2/1 3/1\n",  # all textured
        b"v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1//1 2//1 3//1\ng b\nf 1 2 3\n",  # none textured
        b"# no faces\nv 0 0 0\nvt 0 0\n",
    ],
    ids=["all", "none", "no-faces"],
)
def test_files_whose_faces_agree_are_left_as_they_are(text):
    assert uniform_texture_coordinates(text) is text


def test_the_private_copy_is_uniform_and_the_original_untouched(tmp_path):
    mesh = tmp_path / "arm" / "meshes" / "m.obj"
    mesh.parent.mkdir(parents=True)
    mesh.write_bytes(MIXED)
    urdf = tmp_path / "arm" / "a.urdf"
    urdf.write_text(
        '<robot name="a"><link name="base"><visual><geometry><mesh filename="meshes/m.obj"/></geometry></visual>'
        "</link></robot>"
    )
    copies_dir = tmp_path / "copies"
    copies_dir.mkdir(mode=0o700)
    copies = copy_meshes(urdf, (), copies_dir)
    (found,) = copies.survey.found
    copy = copies_dir / Path(found).relative_to("/")
    assert copy.read_bytes() == MIXED_WITHOUT_VT
    assert mesh.read_bytes() == MIXED
    assert str(copy) in copies.urdf_text
