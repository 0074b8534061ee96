"""Which files a robot's meshes may be read from, checked before any is read.

Meshes resolve against the URDF's own directory and the ``package_dirs`` the user names
(for example-robot-data robots, its package directory only), never a directory above them:
a URDF under ``/tmp`` must not be able to pull ``/var/...`` into an exported page. A mesh
that is simply not there is no threat, as long as nobody searches further for it:
:func:`survey_meshes` reports it, so that the viewer draws a stand-in (see
:mod:`~cyclic_arm.robot.visuals`) instead of letting Pinocchio look in the ROS package paths.

A check on a path says nothing about what is read at that path later: a mesh swapped for a
symbolic link between the check and the read would put another file's bytes in the page.
So the viewers never read the checked paths again. :func:`copy_meshes` reads the URDF once,
opens each mesh once without following links, checks the descriptor (a regular file, whose
real path lies inside the roots), reads it, and writes the bytes into a private directory;
Pinocchio and meshcat load the copies, named by a URDF text rewritten to point at them.
"""

from __future__ import annotations

import os
import stat
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path, PurePosixPath

from ..errors import ConfigError, RobotModelError
from ..io import read_bounded
from .obj import uniform_texture_coordinates
from .urdf_xml import parse_urdf, read_urdf, read_urdf_text

__all__ = [
    "MAX_MESH_BYTES",
    "MeshCopies",
    "MeshPathError",
    "MeshSurvey",
    "check_mesh_paths",
    "copy_meshes",
    "survey_meshes",
]

#: Largest mesh or texture file read [bytes]: example-robot-data's largest mesh is under 20 MiB.
MAX_MESH_BYTES = 256 * 1024**2
#: The Collada schema's namespace, in which its image library is found.
_COLLADA = "{http://www.collada.org/2005/11/COLLADASchema}"


class MeshPathError(ConfigError, RobotModelError):
    """A mesh (or a texture it names) lies outside the directories a robot's meshes may be read from.

    A :class:`~cyclic_arm.errors.ConfigError` (the fix is a setting, ``[robot] package_dirs``) and,
    for callers that caught it before, a :class:`~cyclic_arm.errors.RobotModelError`.
    """


@dataclass(frozen=True)
class MeshSurvey:
    """Where the meshes of a URDF are, once every one of them has passed the guard.

    Attributes:
        found: the resolved files [paths] Pinocchio loads, one per ``<mesh>`` element found,
            in document order (visual and collision alike).
        missing_visual: URIs of the ``<visual>`` meshes found in no allowed place, in order.
        missing_collision: URIs of the ``<collision>`` meshes found in no allowed place.
        collisions: number of ``<collision>`` elements of the URDF (any geometry).
        roots: the directories meshes may be read from, resolved.
    """

    found: tuple[Path, ...]
    missing_visual: tuple[str, ...]
    missing_collision: tuple[str, ...]
    collisions: int
    roots: tuple[Path, ...]


def _allowed_roots(urdf: Path, package_dirs: tuple[str, ...], roots: tuple[str, ...] | None) -> list[Path]:
    """The directories meshes may be read from, resolved: ``roots``, else ``package_dirs`` and the URDF's directory."""
    named = roots if roots is not None else (*package_dirs, str(urdf.parent))
    return list(dict.fromkeys(Path(p).expanduser().resolve() for p in named))  # each once, in order


def _candidates(name: str, urdf: Path, package_dirs: tuple[str, ...]) -> list[Path]:
    """Where Pinocchio looks for the mesh URI ``name``, in its order.

    ``package://`` and ``model://`` search ``package_dirs``; ``file://`` and an absolute path
    are taken as they are; a relative path is searched in ``package_dirs`` (Pinocchio's rule)
    and, for the reader's sake, in the URDF's directory.
    """
    scheme, sep, rest = name.partition("://")
    if sep:
        if scheme in ("package", "model"):
            return [Path(p) / rest for p in package_dirs]
        if scheme == "file":
            return [Path(rest)]
        raise MeshPathError(
            f"mesh {name!r} of {str(urdf)!r} has a URI scheme {scheme!r} that is not read "
            "(use package://, file:// or a path)",
            field="robot.package_dirs",
        )
    if Path(name).is_absolute():
        return [Path(name)]
    return [Path(p) / name for p in package_dirs] + [urdf.parent / name]


def _dae_textures(dae: Path) -> list[Path]:
    """The image files a Collada mesh names (meshcat's viewer embeds them in the page), resolved.

    Read the way Pinocchio's meshcat viewer reads them: every ``init_from`` under
    ``library_images``, relative to the mesh's directory.
    """
    try:
        lib = ET.parse(dae).find("{http://www.collada.org/2005/11/COLLADASchema}library_images")
    except (ET.ParseError, OSError):  # the viewer cannot parse it either, so embeds nothing
        return []
    if lib is None:
        return []
    found = [Path(e.text) for e in lib.iter() if "init_from" in e.tag and e.text]
    return [(p if p.is_absolute() else dae.parent / p).resolve() for p in found]


def _climbs_out_of_package(name: str) -> bool:
    """Whether a ``package://`` or ``model://`` URI leaves its package with ``..``.

    ``package://pkg/../other/x.stl`` names no file of ``pkg``; what it does name depends on
    where the search lands, so it is refused wherever it points (and whether or not it exists).
    """
    scheme, sep, rest = name.partition("://")
    if not sep or scheme not in ("package", "model"):
        return False
    depth = 0
    for part in PurePosixPath(rest).parts[1:]:
        depth += -1 if part == ".." else (0 if part == "." else 1)
        if depth < 0:
            return True
    return PurePosixPath(rest).parts[:1] == ("..",)


def _geometry_kind(elem: ET.Element, parents: dict[ET.Element, ET.Element]) -> str:
    """``"visual"``, ``"collision"`` or ``"other"``: the URDF element a ``<mesh>`` belongs to."""
    node = parents.get(elem)
    while node is not None:
        if node.tag in ("visual", "collision"):
            return node.tag
        node = parents.get(node)
    return "other"


def _refuse(name: str, path: Path, urdf: Path, roots: list[Path], what: str = "mesh") -> MeshPathError:
    return MeshPathError(
        f"{what} {name!r} of {str(urdf)!r} is {str(path)!r}, outside the package directories "
        f"({', '.join(str(r) for r in roots)}); refusing to read it. To allow it, add its folder "
        f"{str(path.parent)!r} to [robot] package_dirs (load_robot(..., package_dirs=[...]))",
        field="robot.package_dirs",
    )


def _survey_tree(
    tree: ET.ElementTree, urdf: Path, package_dirs: tuple[str, ...], allowed: list[Path]
) -> tuple[MeshSurvey, list[tuple[ET.Element, Path]]]:
    """The survey of the parsed URDF ``tree`` (see :func:`survey_meshes`), and each found mesh element with its file."""
    parents = {child: node for node in tree.iter() for child in node}

    def inside(path: Path) -> bool:
        return any(path.is_relative_to(r) for r in allowed)

    placed: list[tuple[ET.Element, Path]] = []
    missing: dict[str, list[str]] = {"visual": [], "collision": [], "other": []}
    for elem in [*tree.iter("mesh"), *tree.iter("texture")]:
        name = elem.get("filename", "")
        if not name:
            continue
        what = "mesh" if elem.tag == "mesh" else "texture"
        candidates = [c.resolve() for c in _candidates(name, urdf, tuple(package_dirs))]
        existing = [c for c in candidates if c.is_file()]
        for c in existing or candidates:
            if not inside(c):
                raise _refuse(name, c, urdf, allowed, what)
        if _climbs_out_of_package(name):
            raise MeshPathError(
                f"{what} {name!r} of {str(urdf)!r} climbs out of its package with '..'; refusing it. Name the "
                "file inside its own package, with the folder that holds that package in [robot] package_dirs",
                field="robot.package_dirs",
            )
        if not existing:
            if what == "mesh":  # the viewer does not read URDF textures: only a found one matters
                missing[_geometry_kind(elem, parents)].append(name)
            continue
        path = existing[0]
        if path.suffix.lower() == ".dae":
            for tex in _dae_textures(path):
                if not inside(tex):
                    raise _refuse(f"{name} -> texture", tex, urdf, allowed, what)
        if what == "mesh":
            placed.append((elem, path))
    survey = MeshSurvey(
        found=tuple(p for _, p in placed),
        missing_visual=tuple(missing["visual"]),
        missing_collision=tuple(missing["collision"]),
        collisions=sum(1 for _ in tree.iter("collision")),
        roots=tuple(allowed),
    )
    return survey, placed


def _parsed(urdf: Path, text: str) -> ET.ElementTree:
    try:
        return parse_urdf(text)
    except ET.ParseError as exc:
        raise RobotModelError(f"cannot parse URDF {str(urdf)!r}: {exc}", field="robot.urdf") from exc


def survey_meshes(urdf: Path, package_dirs: tuple[str, ...], *, roots: tuple[str, ...] | None = None) -> MeshSurvey:
    """Resolve every mesh of ``urdf``, refuse any that lies outside the allowed directories, list the missing.

    The allowed roots are ``roots`` when given, else ``package_dirs`` and the URDF's own
    directory, and nothing above them: a mesh is read, and embedded in an exported HTML page,
    only from a directory the user or the loader named. Each place Pinocchio may take the
    mesh from (every ``package_dirs`` entry, in order) is resolved, symbolic links included,
    and must lie inside a root; so must the textures a Collada mesh names. A mesh found in
    none of those places, all of them inside the roots, is reported as missing: it must then
    not be handed to Pinocchio, which would search the ROS package paths of the environment
    for it. A missing mesh with a place outside the roots, or a package URI that climbs out
    of its package, is refused as one that exists there would be.

    Returns:
        The found files and the missing visual and collision URIs.

    Raises:
        MeshPathError: a ``ConfigError`` (field ``robot.package_dirs``) naming the file and
            how to allow its folder.
        RobotModelError: the URDF does not parse.
    """
    urdf = Path(urdf)
    allowed = _allowed_roots(urdf, tuple(package_dirs), roots)
    try:
        tree = read_urdf(urdf)
    except ET.ParseError as exc:
        raise RobotModelError(f"cannot parse URDF {str(urdf)!r}: {exc}", field="robot.urdf") from exc
    return _survey_tree(tree, urdf, tuple(package_dirs), allowed)[0]


def check_mesh_paths(urdf: Path, package_dirs: tuple[str, ...], *, roots: tuple[str, ...] | None = None) -> list[Path]:
    """Refuse any mesh of ``urdf`` that lies outside the allowed directories; the found ones, resolved.

    The guard of :func:`survey_meshes` (same arguments and refusals); a mesh found nowhere
    is left out of the list, and the viewers draw a stand-in for it.

    Returns:
        The resolved mesh paths [files], the one Pinocchio loads for each mesh found.

    Raises:
        MeshPathError: a ``ConfigError`` (field ``robot.package_dirs``) naming the file and
            how to allow its folder.
        RobotModelError: the URDF does not parse.
    """
    return list(survey_meshes(urdf, package_dirs, roots=roots).found)


@dataclass(frozen=True)
class MeshCopies:
    """The meshes of a URDF, copied into a private directory from the descriptors the guard checked.

    Attributes:
        survey: the guard's survey; its ``found`` are the original files.
        urdf_text: the URDF, each found mesh's ``filename`` replaced by its copy's absolute path.
        directory: where the copies are; a copy of ``/a/b.stl`` is ``directory/a/b.stl``.
    """

    survey: MeshSurvey
    urdf_text: str
    directory: Path

    def source(self, copy: str | Path) -> Path:
        """The original file a copy was read from (a path outside :attr:`directory` is returned as it is)."""
        path = Path(copy)
        return Path("/") / path.relative_to(self.directory) if path.is_relative_to(self.directory) else path


def _read_checked(path: Path, allowed: list[Path], name: str, urdf: Path, what: str) -> bytes:
    """The bytes of ``path``, read from one descriptor checked to be a regular file inside ``allowed``.

    The file is opened once, without following a link in its last component (``path`` is
    resolved, so a link there appeared after the check) and without blocking on a FIFO; the
    descriptor's real path (``/proc/self/fd``) must lie inside a root, so a directory above it
    swapped for a link is caught too; at most :data:`MAX_MESH_BYTES` are read.
    """
    flags = os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise MeshPathError(
            f"{what} {name!r} of {str(urdf)!r} changed while it was checked ({str(path)!r}: "
            f"{exc.strerror or type(exc).__name__}); refusing it",
            field="robot.package_dirs",
        ) from None
    try:
        proc = f"/proc/self/fd/{fd}"
        real = Path(os.readlink(proc)) if os.path.islink(proc) else path
        if not any(real.is_relative_to(r) for r in allowed):
            raise _refuse(name, real, urdf, allowed, what)
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise MeshPathError(f"{what} {name!r} of {str(urdf)!r} is not a regular file", field="robot.package_dirs")
        data = read_bounded(fd, MAX_MESH_BYTES)
        if data is None:
            raise MeshPathError(
                f"{what} {name!r} of {str(urdf)!r} is larger than {MAX_MESH_BYTES} bytes", field="robot.package_dirs"
            )
        return data
    finally:
        os.close(fd)


def _write_copy(directory: Path, source: Path, data: bytes) -> Path:
    dest = directory / source.relative_to("/")
    dest.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    fd = os.open(dest, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW | os.O_CLOEXEC, 0o600)
    with os.fdopen(fd, "wb") as out:
        out.write(data)
    return dest


def _copy_dae(
    data: bytes, path: Path, directory: Path, allowed: list[Path], name: str, urdf: Path
) -> tuple[bytes, list[Path]]:
    """The Collada mesh ``data`` (read from ``path``) with each texture copied and named by its copy's path."""
    try:
        lib = ET.fromstring(data).find(f"{_COLLADA}library_images")
    except ET.ParseError:  # the viewer cannot parse it either, so reads no texture
        return data, []
    copies = []
    for elem in [] if lib is None else [e for e in lib.iter() if "init_from" in e.tag and e.text]:
        raw = elem.text
        given = Path(raw)
        source = (given if given.is_absolute() else path.parent / given).resolve()
        if not source.is_file():
            continue  # the viewer draws the mesh without it
        texture = _read_checked(source, allowed, f"{name} -> texture", urdf, "mesh")
        dest = directory / source.relative_to("/")
        if not dest.exists():
            dest = _write_copy(directory, source, texture)
        copies.append(dest)
        # the viewer reads the texture at the path the mesh names: name the copy
        data = data.replace(f">{raw}<".encode(), f">{dest}<".encode())
    return data, copies


def copy_meshes(
    urdf: Path, package_dirs: tuple[str, ...], directory: Path, *, roots: tuple[str, ...] | None = None
) -> MeshCopies:
    """Survey the meshes of ``urdf`` and copy every found one into ``directory``, read once from a checked descriptor.

    The URDF is read once; its meshes pass the guard of :func:`survey_meshes` (same arguments
    and refusals); each found mesh (and each texture a Collada mesh names) is opened once
    without following links, its descriptor checked to be a regular file inside the roots, and
    its bytes written under ``directory`` (an OBJ mesh with its texture coordinates made uniform,
    :func:`~cyclic_arm.robot.obj.uniform_texture_coordinates`). The returned URDF text names the copies, so that
    whatever loads it reads the bytes that were checked.

    Args:
        urdf: the URDF file.
        package_dirs: directories ``package://`` URIs resolve against.
        directory: an empty private directory (mode 0700) the copies go into.
        roots: the only directories meshes may be read from (None: ``package_dirs`` and the URDF's).

    Raises:
        MeshPathError: a mesh outside the roots, or one that changed while it was checked.
        RobotModelError: the URDF does not parse or cannot be read.
    """
    urdf = Path(urdf)
    allowed = _allowed_roots(urdf, tuple(package_dirs), roots)
    try:
        text = read_urdf_text(urdf)
    except OSError as exc:
        raise RobotModelError(f"cannot read URDF {str(urdf)!r}: {exc}", field="robot.urdf") from None
    tree = _parsed(urdf, text)
    survey, placed = _survey_tree(tree, urdf, tuple(package_dirs), allowed)
    directory = Path(directory).resolve()
    done: dict[Path, Path] = {}
    for elem, path in placed:
        if path not in done:
            name = elem.get("filename", "")
            data = _read_checked(path, allowed, name, urdf, "mesh")
            if path.suffix.lower() == ".dae":
                data, _ = _copy_dae(data, path, directory, allowed, name, urdf)
            elif path.suffix.lower() == ".obj":
                data = uniform_texture_coordinates(data)  # the viewer cannot merge groups that disagree
            done[path] = _write_copy(directory, path, data)
        elem.set("filename", str(done[path]))
    return MeshCopies(survey=survey, urdf_text=ET.tostring(tree.getroot(), encoding="unicode"), directory=directory)
